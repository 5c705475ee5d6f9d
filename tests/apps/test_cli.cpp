#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>

#include <zlib.h>

#include "commands.hpp"
#include "contact_query.hpp"
#include "font.hpp"
#include "plot.hpp"
#include "workloads.hpp"
#include "../mutate.hpp"
#include "../png.hpp"
#include "../scratch.hpp"

using namespace hemo;
namespace fs = std::filesystem;

namespace {

fs::path tmp(const std::string& name) { return test::scratch_dir("cli") / name; }

void write(const fs::path& p, const std::string& s) { std::ofstream(p) << s; }

std::string mesh_path() { return (fs::path(HEMO_DATA_DIR) / "meshes" / "liver_openhelp_2052.stl").string(); }

/// Particles around the liver (mm), some moving 3 mm per step.
std::string particles_csv(bool with_prev) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> ux(-130, 51), uy(-22, 168), uz(39, 212);
  std::ostringstream s;
  s << (with_prev ? "x,y,z,x_prev,y_prev,z_prev\n" : "x,y,z\n");
  for (int i = 0; i < 3000; ++i) {
    const float x = ux(rng), y = uy(rng), z = uz(rng);
    s << x << ',' << y << ',' << z;
    if (with_prev) s << ',' << x << ',' << y << ',' << z + 3.0f;
    s << '\n';
  }
  return s.str();
}

struct CliRun {
  int code;
  std::string out, err;
};

CliRun detect(apps::DetectOptions o) {
  std::ostringstream out, err;
  const int code = apps::detect_command(o, out, err);
  return {code, out.str(), err.str()};
}

}  // namespace

TEST(DetectCli, OutputContractAndDetectorAgreement) {
  write(tmp("p.csv"), particles_csv(true));
  apps::DetectOptions o;
  o.mesh = mesh_path();
  o.particles = tmp("p.csv").string();
  o.radius = 1.0;
  std::string reference;
  for (const char* d : {"brute", "reused", "standalone", "paper"}) {
    o.detector = d;
    const CliRun r = detect(o);
    ASSERT_EQ(r.code, 0) << r.err;
    std::istringstream in(r.out);
    std::string line;
    std::getline(in, line);
    EXPECT_EQ(line, "particle,triangle,distance");
    long last_p = -1, last_t = -1, rows = 0;
    while (std::getline(in, line)) {
      long p, t;
      double dist;
      char c1, c2;
      std::istringstream ls(line);
      ASSERT_TRUE(ls >> p >> c1 >> t >> c2 >> dist) << line;
      EXPECT_TRUE(p > last_p || (p == last_p && t > last_t)) << "rows must be sorted by particle, then triangle";
      EXPECT_GE(dist, 0.0);
      EXPECT_LT(t, 2052);
      EXPECT_LT(p, 3000);
      last_p = p;
      last_t = t;
      ++rows;
    }
    EXPECT_NE(r.err.find("contacts"), std::string::npos) << "summary goes to stderr";
    if (std::string(d) == "brute") {
      reference = r.out;
      EXPECT_GT(rows, 50);
    } else if (std::string(d) != "paper") {
      EXPECT_EQ(r.out, reference) << d << " must equal brute force";
    }
  }
  // --out writes the same CSV to a file.
  o.detector = "reused";
  o.out = tmp("contacts.csv").string();
  ASSERT_EQ(detect(o).code, 0);
  std::ifstream f(o.out);
  std::stringstream ss;
  ss << f.rdbuf();
  EXPECT_EQ(ss.str(), reference);
}

TEST(DetectCli, OutReplacesOnlyAnEarlierContactsFileOrAnEmptyOne) {
  write(tmp("p_out.csv"), "x,y,z\n0,0,0\n");
  write(tmp("tri.obj"), "v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\n");
  apps::DetectOptions o;
  o.mesh = tmp("tri.obj").string();
  o.particles = tmp("p_out.csv").string();
  o.radius = 0.5;
  const std::string contacts = "particle,triangle,distance\n0,0,0\n";
  auto content = [](const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  };
  // A file that is not an earlier output (a path given by a slip: notes, a mesh, a scene) is kept.
  for (const std::string& kept : {std::string("my notes\n"), std::string("particle,triangle,distance,extra\n1,2,3,4\n"),
                                  std::string("particle,triangle")}) {
    write(tmp("kept.txt"), kept);
    o.out = tmp("kept.txt").string();
    const CliRun r = detect(o);
    EXPECT_NE(r.code, 0) << kept;
    EXPECT_NE(r.err.find("refusing to overwrite"), std::string::npos) << r.err;
    EXPECT_EQ(content(tmp("kept.txt")), kept) << "the user's file must be untouched";
  }
  // An earlier run's output (also with CRLF line ends, as a spreadsheet saves it) and an empty
  // file are replaced: a tool that reruns detect into the same path keeps working.
  for (const std::string& old : {std::string("particle,triangle,distance\n5,6,0.25\n"), std::string("particle,triangle,distance\r\n"),
                                 std::string("particle,triangle,distance"), std::string()}) {
    write(tmp("again.csv"), old);
    o.out = tmp("again.csv").string();
    const CliRun r = detect(o);
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(content(tmp("again.csv")), contacts);
  }
  // A folder is named as such.
  fs::create_directories(tmp("a_folder"));
  o.out = tmp("a_folder").string();
  const CliRun r = detect(o);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("is a folder"), std::string::npos) << r.err;
}

TEST(DetectCli, WithoutPreviousColumnsPreviousEqualsCurrent) {
  write(tmp("p3.csv"), particles_csv(false));
  apps::DetectOptions o;
  o.mesh = mesh_path();
  o.particles = tmp("p3.csv").string();
  o.radius = 2.0;
  const CliRun a = detect(o);
  ASSERT_EQ(a.code, 0) << a.err;
  // The same particles written with x_prev = x must give the same contacts.
  std::istringstream in(particles_csv(false));
  std::ostringstream six;
  std::string line;
  std::getline(in, line);
  six << "x,y,z,x_prev,y_prev,z_prev\n";
  while (std::getline(in, line)) six << line << ',' << line << '\n';
  write(tmp("p6.csv"), six.str());
  o.particles = tmp("p6.csv").string();
  const CliRun b = detect(o);
  ASSERT_EQ(b.code, 0) << b.err;
  EXPECT_EQ(a.out, b.out);
}

TEST(DetectCli, MovingMeshNeedsSameTrianglesAndCatchesSweptParticles) {
  // A mesh moved by 5 mm along z: particles between the two positions are swept.
  SurfaceMesh m;
  ASSERT_TRUE(load_mesh(mesh_path(), m).ok());
  SurfaceMesh lifted = m;
  for (Vec3f& v : lifted.vertices) v.z() += 5.0f;
  ASSERT_TRUE(save_stl(tmp("lifted.stl"), lifted).ok());
  write(tmp("p.csv"), particles_csv(true));
  apps::DetectOptions o;
  o.mesh = tmp("lifted.stl").string();
  o.particles = tmp("p.csv").string();
  o.radius = 0.5;
  const CliRun still = detect(o);
  o.mesh_prev = mesh_path();
  const CliRun moving = detect(o);
  ASSERT_EQ(moving.code, 0) << moving.err;
  EXPECT_GT(std::count(moving.out.begin(), moving.out.end(), '\n'), std::count(still.out.begin(), still.out.end(), '\n'));
  // Previous mesh with other triangles: refused with a message.
  SurfaceMesh fewer = m;
  fewer.triangles.pop_back();
  ASSERT_TRUE(save_stl(tmp("fewer.stl"), fewer).ok());
  o.mesh_prev = tmp("fewer.stl").string();
  const CliRun bad = detect(o);
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.err.find("same triangles"), std::string::npos) << bad.err;
}

TEST(DetectCli, BadInputGivesAClearMessageAndNonZeroExit) {
  write(tmp("ok.csv"), "x,y,z\n1,2,3\n");
  struct Case {
    std::string csv;
    const char* expect;
  };
  const Case cases[] = {
      {"", "empty"},
      {"a,b,c\n1,2,3\n", "header"},
      {"x,y,z\n1,2\n", "expected 3 values"},
      {"x,y,z\n1,two,3\n", "not a number"},
      {"x,y,z\n1,nan,3\n", "NaN"},
      {"x,y,z\n1,1e300,3\n", "absurdly large"},
      {"x,y,z,x_prev,y_prev,z_prev\n1,2,3,4,5\n", "expected 6 values"},
  };
  apps::DetectOptions o;
  o.mesh = mesh_path();
  o.radius = 1.0;
  int k = 0;
  for (const Case& c : cases) {
    const fs::path p = tmp("bad" + std::to_string(k++) + ".csv");
    write(p, c.csv);
    o.particles = p.string();
    const CliRun r = detect(o);
    EXPECT_NE(r.code, 0) << c.csv;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.csv << " -> " << r.err;
    EXPECT_TRUE(r.out.empty()) << "no partial output on error";
  }
  o.particles = tmp("ok.csv").string();
  o.detector = "octree";
  EXPECT_NE(detect(o).err.find("unknown detector"), std::string::npos);
  o.detector = "reused";
  o.radius = -1;
  EXPECT_NE(detect(o).err.find("--radius"), std::string::npos);
  o.radius = 1e30;  // finite, but no mesh is that large: the message says what the limit is
  EXPECT_NE(detect(o).err.find("--radius must be a positive length of at most 1e6 (got 1e+30)"), std::string::npos);
  o.radius = 1;
  o.support = 1e9;
  EXPECT_NE(detect(o).err.find("--support must be a positive length of at most 1e6 (got 1e+09)"), std::string::npos);
  o.support = 0;
  o.mesh = tmp("missing.stl").string();
  EXPECT_NE(detect(o).err.find("no such file"), std::string::npos);
  o.mesh = mesh_path();
  o.out = tmp("ok.csv").string();  // would overwrite the input
  const CliRun r = detect(o);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("refusing to overwrite"), std::string::npos);
  std::ifstream f(tmp("ok.csv"));
  std::string content((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  EXPECT_EQ(content, "x,y,z\n1,2,3\n") << "the input file must be untouched";
  // Particles far out of range: a clear error, not a huge allocation.
  write(tmp("far.csv"), "x,y,z\n0,0,0\n1e12,0,0\n");
  o.out.clear();
  o.particles = tmp("far.csv").string();
  const CliRun far = detect(o);
  EXPECT_NE(far.code, 0);
  EXPECT_NE(far.err.find("out of range"), std::string::npos) << far.err;
}

// Damaged particle files (a changed byte, a lost or repeated span, a cut, a number made extreme or
// a word): `hemo detect` either writes the contract's CSV (its header, then one row per contact)
// and exits 0, or names the problem and exits 2; never a throw or another code. Both outcomes must
// occur, or the mutations test nothing.
TEST(DetectCli, DamagedParticleFilesGiveContactsOrAMessage) {
  std::ostringstream valid;
  valid << "x,y,z,x_prev,y_prev,z_prev\n";
  for (int i = 0; i < 40; ++i)  // around and through the liver's upper surface (mm)
    valid << -40 + 2 * i << ',' << 70 << ',' << 150 + (i % 7) << ',' << -40 + 2 * i << ',' << 70 << ',' << 200 << '\n';
  apps::DetectOptions o;
  o.mesh = mesh_path();
  o.particles = tmp("damaged.csv").string();
  o.radius = 1.0;
  write(o.particles, valid.str());
  const CliRun base = detect(o);
  ASSERT_EQ(base.code, 0) << "the undamaged file must run";
  EXPECT_GT(std::count(base.out.begin(), base.out.end(), '\n'), 10) << "its paths cross the liver";
  test::Mutator mutate(20261224);
  const test::Outcomes n = test::try_damaged(mutate, valid.str(), 300, [&](const std::string& damaged, int trial) {
    write(o.particles, damaged);
    const CliRun r = detect(o);
    if (r.code == 0) {
      EXPECT_EQ(r.out.rfind("particle,triangle,distance\n", 0), 0u) << "trial " << trial;
    } else {
      EXPECT_EQ(r.code, 2) << "trial " << trial;
      EXPECT_EQ(r.err.rfind("hemo detect: ", 0), 0u) << r.err;
    }
    return r.code == 0;
  });
  EXPECT_GT(n.accepted, 0);
  EXPECT_GT(n.refused, 0);
}

TEST(BenchCli, NnpsJsonHasTheContractFields) {
  apps::NnpsBenchOptions o;
  o.sizes = {3000};
  o.threads = {1};
  o.min_seconds = 0.0;
  o.json = true;
  std::ostringstream out, err;
  ASSERT_EQ(apps::bench_nnps(o, out, err), 0);
  for (const char* key : {"\"particles\"", "\"threads\"", "\"ns_per_particle\"", "\"avg_neighbors\"", "\"sph_step_ms\""})
    EXPECT_NE(out.str().find(key), std::string::npos) << key;
}

// A short run of the real-time benchmark: PBF by default with its speed settings, both solvers
// report the same fields, nothing ends inside the liver or is lost; a bad setting is refused.
TEST(BenchCli, RealtimeRunsBothImplicitSolversAndReportsTheirSettings) {
  for (const char* solver : {"pbf", "dfsph"}) {
    apps::RealtimeBenchOptions o;
    if (std::string(solver) == "dfsph") o.solver = solver, o.cfl = 2.0f;
    o.particles = 800;
    o.seconds = 0.05;
    o.json = true;
    std::ostringstream out, err;
    ASSERT_EQ(apps::bench_realtime(o, out, err), 0) << err.str();
    const nlohmann::json rows = nlohmann::json::parse(out.str());
    ASSERT_EQ(rows.size(), 1u);
    const nlohmann::json& r = rows[0];
    EXPECT_EQ(r["solver"], solver);
    for (const char* key : {"realtime_factor", "mean_dt_ms", "ms_per_step", "pressure_iterations", "density_error_max",
                            "max_iterations", "max_time_step_ms", "steps_limited_by", "collision_ms", "boundary_ms"})
      EXPECT_TRUE(r.contains(key)) << solver << ": " << key;
    EXPECT_EQ(r["inside_at_end"], 0) << solver;
    EXPECT_EQ(r["lost"], 0) << solver;
    EXPECT_EQ(r["particles"], 800) << solver;
    EXPECT_GT(r["steps"].get<int>(), 0);
    if (std::string(solver) == "pbf") {
      EXPECT_FLOAT_EQ(r["cfl"].get<float>(), 4.0f);
      EXPECT_EQ(r["max_iterations"], 4);
      EXPECT_FLOAT_EQ(r["relaxation"].get<float>(), 1.2f);
      EXPECT_LE(r["pressure_iterations"].get<double>(), 4.0);
      EXPECT_NEAR(r["max_time_step_ms"].get<double>(), 1e3 / 240.0, 1e-3);
    }
  }
  apps::RealtimeBenchOptions bad;
  bad.solver = "dfsph";
  bad.cfl = 9.0f;  // beyond DFSPH's 4
  std::ostringstream out, err;
  EXPECT_EQ(apps::bench_realtime(bad, out, err), 2);
  EXPECT_NE(err.str().find("cfl"), std::string::npos) << err.str();
}

// --repeat: every run from a fresh scene simulates the same flow (the counters agree), the
// timings are the runs' medians and every run's factor is listed; 0 runs is refused.
TEST(BenchCli, RealtimeRepeatsReportMediansOfRunsThatAgree) {
  apps::RealtimeBenchOptions o;
  o.particles = 600;
  o.seconds = 0.05;
  o.repeat = 3;
  o.json = true;
  std::ostringstream out, err;
  ASSERT_EQ(apps::bench_realtime(o, out, err), 0) << err.str();
  const nlohmann::json r = nlohmann::json::parse(out.str()).at(0);
  EXPECT_EQ(r["runs"], 3);
  ASSERT_EQ(r["realtime_factor_runs"].size(), 3u);
  EXPECT_TRUE(r["runs_agree"].get<bool>());
  std::vector<double> f;
  for (const auto& x : r["realtime_factor_runs"]) f.push_back(x.get<double>());
  std::sort(f.begin(), f.end());
  // The median wall time is the median factor's run's.
  EXPECT_NEAR(r["realtime_factor"].get<double>(), f[1], 1e-9 * f[1]);
  EXPECT_NEAR(r["realtime_factor"].get<double>(), r["simulated_s"].get<double>() / r["wall_s"].get<double>(), 1e-12);
  EXPECT_EQ(r["inside_at_end"], 0);
  EXPECT_EQ(r["lost"], 0);

  o.json = false;
  std::ostringstream md, md_err;
  ASSERT_EQ(apps::bench_realtime(o, md, md_err), 0) << md_err.str();
  EXPECT_NE(md.str().find("3 runs, medians above"), std::string::npos) << md.str();
  EXPECT_NE(md.str().find("every run's counters equal the first's"), std::string::npos) << md.str();

  o.repeat = 0;
  std::ostringstream bad_out, bad_err;
  EXPECT_EQ(apps::bench_realtime(o, bad_out, bad_err), 2);
  EXPECT_NE(bad_err.str().find("--repeat"), std::string::npos) << bad_err.str();
}

TEST(DemoCli, LiverDemoPoursWithTheImplicitSolverAndWritesTheLiverAlone) {
  // The README's main demo, shortened: DFSPH with the liver and its tray as SPH boundaries. The
  // liver frames hold the liver's 13,070 triangles only (the tray is a boundary, not an organ),
  // and no blood may end a frame inside it.
  apps::DemoOptions o;
  o.out_dir = tmp("demo").string();
  o.seconds = 0.3;
  o.fps = 10.0;
  std::ostringstream out, err;
  ASSERT_EQ(apps::demo_liver(o, out, err), 0) << err.str() << out.str();
  EXPECT_NE(out.str().find("DFSPH, tissue as SPH boundary"), std::string::npos) << out.str();
  EXPECT_NE(out.str().find("inside the liver 0 particles at most over 4 frame checks"), std::string::npos) << out.str();
  for (const char* f : {"blood.pvd", "liver.pvd", "blood_0003.vtp", "liver_0003.vtp"})
    EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / f)) << f;
  std::ifstream in(fs::path(o.out_dir) / "liver_0003.vtp");
  const std::string vtp((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(vtp.find("NumberOfPolys=\"13070\""), std::string::npos);
}

TEST(DemoCli, ColumnDemoCollapsesWithTheImplicitSolverBetweenTissueWalls) {
  // 0.1 s of the dam break: T = t sqrt(g / a) = 1.4, where Martin & Moyce's surge front stood at
  // Z = 2.3 column widths (0.11 m); a column held by nothing but the clamp, or not falling, fails.
  apps::DemoOptions o;
  o.out_dir = tmp("demo_column").string();
  o.seconds = 0.1;
  o.fps = 10.0;
  std::ostringstream out, err;
  ASSERT_EQ(apps::demo_column(o, out, err), 0) << err.str() << out.str();
  EXPECT_NE(out.str().find("DFSPH, walls as SPH boundary"), std::string::npos) << out.str();
  EXPECT_NE(out.str().find("lost 0"), std::string::npos) << out.str();
  const std::string text = out.str();
  const std::size_t at = text.find("surge front      x = ");
  ASSERT_NE(at, std::string::npos) << text;
  const double front = std::stod(text.substr(at + 21));
  EXPECT_GT(front, 0.09) << text;
  EXPECT_LT(front, 0.14) << text;
  for (const char* f : {"blood.pvd", "walls.vtp", "blood_0001.vtp"}) EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / f)) << f;
}

TEST(ValidateCli, RefusesANonEmptyOutputFolderAndKeepsItsFiles) {
  const fs::path dir = tmp("validate_out");
  fs::create_directories(dir);
  write(dir / "mine.txt", "user data");
  apps::ValidateOptions o;
  o.out_dir = dir.string();
  std::ostringstream out, err;
  EXPECT_EQ(apps::validate_command(o, out, err), 2);
  EXPECT_NE(err.str().find("hemo validate"), std::string::npos) << err.str();
  std::ifstream in(dir / "mine.txt");
  std::string kept;
  std::getline(in, kept);
  EXPECT_EQ(kept, "user data");
  EXPECT_FALSE(fs::exists(dir / "report.md"));
}

TEST(ValidateCli, NamesABadCaseOrResolutionListBeforeTouchingTheOutputFolder) {
  apps::ValidateOptions o;
  o.out_dir = tmp("validate_bad_options").string();
  auto problem = [&](std::vector<std::string> cases, std::vector<int> res) {
    o.cases = std::move(cases);
    o.dam_resolutions = std::move(res);
    return apps::validate_options_problem(o);
  };
  EXPECT_EQ(problem({}, {32, 40}), "");
  EXPECT_EQ(problem({"tank", "plate"}, {24}), "");
  EXPECT_NE(problem({"tanks"}, {32, 40}).find("unknown case 'tanks'"), std::string::npos);
  EXPECT_NE(problem({"plate", "tank", "plate"}, {32, 40}).find("case 'plate' named twice"), std::string::npos);
  EXPECT_NE(problem({}, {}).find("at least one"), std::string::npos);
  EXPECT_NE(problem({}, {32, 32}).find("must increase (32 then 32)"), std::string::npos);
  EXPECT_NE(problem({}, {7, 32}).find("7 particles per column width is outside 8..96"), std::string::npos);
  EXPECT_NE(problem({}, {32, 97}).find("97"), std::string::npos);
  std::ostringstream out, err;
  o.cases = {"dam_break"};
  o.dam_resolutions = {40, 32};
  EXPECT_EQ(apps::validate_command(o, out, err), 2);
  EXPECT_NE(err.str().find("hemo validate: --dam-resolutions must increase"), std::string::npos) << err.str();
  EXPECT_FALSE(fs::exists(o.out_dir));
}

TEST(ValidateCli, RunsTheChosenCasesAtTheChosenResolutionsAndChecksEachFinerRunAgainstTheOneBefore) {
  apps::ValidateOptions o;
  o.out_dir = tmp("validate_dam_only").string();
  o.overwrite = true;
  o.cases = {"dam_break"};
  o.dam_resolutions = {8, 12};
  std::ostringstream out, err;
  const int rc = apps::validate_command(o, out, err);
  ASSERT_TRUE(rc == 0 || rc == 1) << err.str();
  const std::string md = out.str();
  EXPECT_EQ(md.find("## Hydrostatic tank"), std::string::npos);
  EXPECT_EQ(md.find("## Drop on a plate"), std::string::npos);
  EXPECT_NE(md.find("Cases run (`--cases`): dam_break"), std::string::npos);
  // Every implicit solver at both resolutions with both boundary models, WCSPH at the first;
  // a finer row is marked "finer not closer" exactly when its error is not below the coarser one's.
  int rows = 0;
  for (const char* solver : {"dfsph", "pbf", "wcsph"})
    for (const char* model : {"akinci", "short"}) {
      double previous = -1.0;
      for (int per_a : {8, 12}) {
        const std::string head = std::string("| ") + solver + " | " + model + " | " + std::to_string(per_a) + " | ";
        const std::size_t at = md.find(head);
        const bool expected = std::string(solver) != "wcsph" || per_a == 8;
        ASSERT_EQ(at != std::string::npos, expected) << head << "\n" << md;
        if (!expected) continue;
        ++rows;
        std::vector<std::string> cells;
        std::stringstream line(md.substr(at + 1, md.find('\n', at) - at - 1));
        for (std::string c; std::getline(line, c, '|');) cells.push_back(c);
        ASSERT_GE(cells.size(), 11u) << line.str();
        const double error = std::stod(cells[8]);  // "max rel. error", in %
        const bool marked = cells[10].find("finer not closer") != std::string::npos;
        const bool within = error < 10.0 && std::abs(std::stod(cells[7])) <= 0.2 + 1e-6;
        if (std::string(solver) != "wcsph" && previous >= 0.0 && within) EXPECT_EQ(marked, error >= previous) << line.str();
        else EXPECT_FALSE(marked) << line.str();
        previous = error;
        EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / ("dam_break_" + std::string(solver) + "_" + model + "_" +
                                                      std::to_string(per_a) + ".csv")));
      }
    }
  EXPECT_EQ(rows, 10);
  EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / "dam_break.png"));
  EXPECT_FALSE(fs::exists(fs::path(o.out_dir) / "hydrostatic.png"));
  // The error plot: the runs' curves in their colours (and their legend swatches), the report
  // naming the picture.
  const std::vector<unsigned char> rgb = hemo::test::read_png(fs::path(o.out_dir) / "dam_break_error.png", 720, 480);
  ASSERT_FALSE(rgb.empty());
  std::size_t coloured = 0;  // neither the background, the grid's grey nor the black of axes and words
  for (std::size_t q = 0; q + 2 < rgb.size(); q += 3)
    coloured += !(rgb[q] == rgb[q + 1] && rgb[q + 1] == rgb[q + 2]);
  EXPECT_GT(coloured, 10u * 200u);  // ten runs' curves (their swatches alone: ~400 pixels)
  EXPECT_NE(md.find("![error of the surge front](dam_break_error.png)"), std::string::npos);
}

TEST(Plot, WritesAWellFormedPng) {
  apps::Plot p;
  p.width = 120;
  p.height = 80;
  apps::PlotSeries line;
  line.points = {{0.0f, 0.0f}, {1.0f, 1.0f}};
  line.color = {255, 0, 0};
  p.series.push_back(line);
  const fs::path file = tmp("plot.png");
  ASSERT_TRUE(apps::write_plot_png(p, file).ok());
  const std::vector<unsigned char> rgb = hemo::test::read_png(file, 120, 80);
  ASSERT_FALSE(rgb.empty());
  EXPECT_GT(hemo::test::count_colour(rgb, 120, 0, 120, 0, 80, {255, 0, 0}), 20u);  // the plot's red line
}

TEST(Plot, TitleAxisNamesAndLegendAreDrawnWhereTheyBelong) {
  // One labelled series whose data lie in the plot's lower right: its colour can reach the top
  // left only through the legend's swatch. A second series without a label stays out of it.
  const std::array<unsigned char, 3> teal{0, 128, 128}, plum{128, 0, 128}, black{0, 0, 0};
  auto make = [&](bool words) {
    apps::Plot p;
    p.width = 400;
    p.height = 300;
    apps::PlotSeries s;
    s.points = {{0.7f, 0.1f}, {0.95f, 0.3f}};
    s.color = teal;
    apps::PlotSeries quiet;
    quiet.points = {{0.8f, 0.05f}, {0.9f, 0.1f}};
    quiet.color = plum;
    if (words) {
      p.title = "Title of the plot";
      p.x_label = "x (mm)";
      p.y_label = "pressure (Pa)";
      s.label = "teal series, 40 per a";
    }
    p.series = {s, quiet};
    const fs::path file = tmp(words ? "plot_words.png" : "plot_bare.png");
    EXPECT_TRUE(apps::write_plot_png(p, file).ok());
    return hemo::test::read_png(file, 400, 300);
  };
  const std::vector<unsigned char> with = make(true), without = make(false);
  ASSERT_FALSE(with.empty());
  ASSERT_FALSE(without.empty());
  // Legend: the plot area starts at x 84, y 32 with words; its swatch is in the first 40 pixels
  // of the area's top left, the entry's words to its right.
  EXPECT_GT(hemo::test::count_colour(with, 400, 84, 124, 32, 60, teal), 10u);
  EXPECT_GT(hemo::test::count_colour(with, 400, 124, 260, 32, 60, black), 40u);
  EXPECT_EQ(hemo::test::count_colour(with, 400, 84, 260, 32, 60, plum), 0u);
  EXPECT_EQ(hemo::test::count_colour(without, 400, 70, 260, 20, 60, teal), 0u);
  // Title band above the area, x name below the tick labels, y name left of them.
  EXPECT_GT(hemo::test::count_colour(with, 400, 0, 400, 8, 20, black), 40u);
  EXPECT_EQ(hemo::test::count_colour(without, 400, 0, 400, 0, 14, black), 0u);
  EXPECT_GT(hemo::test::count_colour(with, 400, 84, 380, 280, 292, black), 20u);
  EXPECT_GT(hemo::test::count_colour(with, 400, 4, 16, 32, 238, black), 40u);
  EXPECT_EQ(hemo::test::count_colour(without, 400, 4, 16, 0, 300, black), 0u);
}

// The legend takes the corner of the plot area where it hides the fewest of the series' pixels
// (the top left first), and where every corner would hide some, the right of a narrower area.
TEST(Plot, TheLegendMovesToAFreeCornerOrBesideTheAxes) {
  const std::array<unsigned char, 3> teal{0, 128, 128}, plum{128, 0, 128}, black{0, 0, 0};
  auto draw = [&](int width, std::vector<std::pair<float, float>> a, std::vector<std::pair<float, float>> b,
                  const std::string& name) {
    apps::Plot p;
    p.width = width;
    p.height = 300;
    p.title = "Title";
    p.x_label = "x";
    p.y_label = "y";
    apps::PlotSeries s;
    s.points = std::move(a);
    s.color = teal;
    s.label = "teal series, 40 per a";  // 21 characters: a box 160 pixels wide
    apps::PlotSeries quiet;
    quiet.points = std::move(b);
    quiet.color = plum;
    p.series = {s, quiet};
    EXPECT_TRUE(apps::write_plot_png(p, tmp(name)).ok());
    return hemo::test::read_png(tmp(name), width, 300);
  };
  // The plot area: x 84..380, y 32..238 at 400 x 300 with words. Data across the top left only:
  // the legend's swatch and words lie in the area's top right (the teal line stays left of x 180).
  const std::vector<unsigned char> tr = draw(400, {{0.0f, 1.0f}, {0.3f, 0.7f}}, {{0.0f, 0.9f}, {0.2f, 0.8f}}, "legend_tr.png");
  ASSERT_FALSE(tr.empty());
  EXPECT_GT(hemo::test::count_colour(tr, 400, 232, 380, 32, 60, teal), 10u);
  EXPECT_GT(hemo::test::count_colour(tr, 400, 232, 380, 32, 60, black), 40u);
  EXPECT_EQ(hemo::test::count_colour(tr, 400, 232, 380, 32, 60, plum), 0u);
  // An X across the whole area hides something in every corner: at 640 pixels wide the legend
  // goes right of the area, which ends 8 pixels left of it (x 464), the axis with it.
  const std::vector<unsigned char> out = draw(640, {{0.0f, 0.0f}, {1.0f, 1.0f}}, {{0.0f, 1.0f}, {1.0f, 0.0f}}, "legend_out.png");
  ASSERT_FALSE(out.empty());
  EXPECT_GT(hemo::test::count_colour(out, 640, 470, 640, 32, 60, teal), 10u);  // the swatch
  EXPECT_GT(hemo::test::count_colour(out, 640, 470, 640, 32, 60, black), 40u);  // its words
  EXPECT_EQ(hemo::test::count_colour(out, 640, 470, 640, 60, 300, teal), 0u);  // nothing of the data
  EXPECT_EQ(hemo::test::count_colour(out, 640, 470, 640, 0, 300, plum), 0u);
  EXPECT_EQ(hemo::test::count_colour(out, 640, 468, 640, 236, 241, black), 0u);  // the x axis ends at the area
  EXPECT_GT(hemo::test::count_colour(out, 640, 84, 460, 236, 241, black), 300u);
  // The same X at 400 pixels: outside would leave the area under half its width, so the legend
  // stays in a corner (the top left, where the X's arms hide as little as anywhere).
  const std::vector<unsigned char> in = draw(400, {{0.0f, 0.0f}, {1.0f, 1.0f}}, {{0.0f, 1.0f}, {1.0f, 0.0f}}, "legend_in.png");
  ASSERT_FALSE(in.empty());
  EXPECT_GT(hemo::test::count_colour(in, 400, 84, 130, 32, 60, teal), 10u);
}

// Points far off the axes' range or not finite (a run that blew up) are drawn as far as they lie
// inside the axes, or not at all: before, a segment to y = 1e30 asked for ~1e30 pixels (an int
// overflow) and a NaN was converted to a pixel index.
TEST(Plot, PointsFarOffTheRangeOrNotFiniteAreClippedOrLeftOut) {
  const std::array<unsigned char, 3> teal{0, 128, 128}, plum{128, 0, 128};
  apps::Plot p;
  p.width = 400;
  p.height = 300;
  apps::PlotSeries line;
  line.points = {{0.0f, 0.5f}, {0.5f, 0.5f}, {0.6f, 1e30f}, {0.7f, std::numeric_limits<float>::quiet_NaN()},
                 {0.8f, -1e30f}, {1.0f, std::numeric_limits<float>::infinity()}};
  line.color = teal;
  line.label = "blown up";
  apps::PlotSeries dots;
  dots.markers = true;
  dots.points = {{0.2f, 0.2f}, {0.3f, 1e30f}, {std::numeric_limits<float>::quiet_NaN(), 0.4f}};
  dots.color = plum;
  p.series = {line, dots};
  const fs::path file = tmp("plot_far.png");
  ASSERT_TRUE(apps::write_plot_png(p, file).ok());
  const std::vector<unsigned char> rgb = hemo::test::read_png(file, 400, 300);
  ASSERT_FALSE(rgb.empty());
  // The plot area: x 70..380, y 20..250. The flat part at y 0.5 (pixel row 135, x 70..225) is
  // drawn, and so is the segment from its end towards y = 1e30: straight up at x ~225, cut at the
  // area's top.
  EXPECT_GT(hemo::test::count_colour(rgb, 400, 80, 220, 130, 140, teal), 100u);
  EXPECT_GT(hemo::test::count_colour(rgb, 400, 222, 230, 20, 125, teal), 150u);
  EXPECT_GT(hemo::test::count_colour(rgb, 400, 80, 140, 190, 210, plum), 20u);   // the one finite dot
}

TEST(Plot, CharactersOutsideThePrintableAsciiAreDrawnAsQuestionMarks) {
  // UTF-8 bytes and control characters: each its own '?' cell, no read outside the font.
  const std::uint8_t* q = apps::glyph5x7('?');
  for (char c : {'\x01', '\n', '\x7f', static_cast<char>(0xc3), static_cast<char>(0xa9)})
    EXPECT_TRUE(std::equal(q, q + apps::kGlyphHeight, apps::glyph5x7(c))) << static_cast<int>(static_cast<unsigned char>(c));
  EXPECT_FALSE(std::equal(q, q + apps::kGlyphHeight, apps::glyph5x7('A')));
  // Every printable character has ink, except the space.
  for (int c = 33; c < 127; ++c) {
    const std::uint8_t* g = apps::glyph5x7(static_cast<char>(c));
    EXPECT_TRUE(std::any_of(g, g + apps::kGlyphHeight, [](std::uint8_t r) { return r != 0; })) << static_cast<char>(c);
  }
  apps::Plot p;
  p.width = 200;
  p.height = 100;
  p.title = "d\xc3\xa9" "bit \x01 \t";
  apps::PlotSeries s;
  s.points = {{0.0f, 0.0f}, {1.0f, 1.0f}};
  s.label = std::string(200, 'W');  // wider than the image: clipped, not written past it
  p.series = {s};
  const fs::path file = tmp("plot_odd.png");
  ASSERT_TRUE(apps::write_plot_png(p, file).ok());
  EXPECT_FALSE(hemo::test::read_png(file, 200, 100).empty());
}

TEST(Plot, AnEmptyOrNonFiniteRangeOrAnImpossibleSizeIsRefusedWithAMessage) {
  auto problem = [](auto change) {
    apps::Plot p;
    change(p);
    const Status s = apps::write_plot_png(p, tmp("plot_bad.png"));
    return s.ok() ? std::string() : s.message();
  };
  EXPECT_EQ(problem([](apps::Plot&) {}), "");
  EXPECT_NE(problem([](apps::Plot& p) { p.x_max = p.x_min; }).find("axis range"), std::string::npos);
  EXPECT_NE(problem([](apps::Plot& p) { p.y_max = std::numeric_limits<float>::quiet_NaN(); }).find("axis range"),
            std::string::npos);
  EXPECT_NE(problem([](apps::Plot& p) { p.y_min = -std::numeric_limits<float>::infinity(); }).find("axis range"),
            std::string::npos);
  EXPECT_NE(problem([](apps::Plot& p) { p.width = 40; }).find("no room"), std::string::npos);
  EXPECT_NE(problem([](apps::Plot& p) { p.height = 100000; }).find("8192"), std::string::npos);
}
