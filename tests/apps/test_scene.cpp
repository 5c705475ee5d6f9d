#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numeric>
#include <random>
#include <sstream>

#include "commands.hpp"
#include "scene_file.hpp"
#include "validation.hpp"
#include "../meshes.hpp"
#include "../mutate.hpp"
#include "../scratch.hpp"

using namespace hemo;
using hemo::test::volume;
using hemo::test::volume_of;
namespace fs = std::filesystem;

namespace {

fs::path tmp_dir(const std::string& name) { return test::scratch_dir("scene") / name; }

fs::path write_scene(const std::string& name, const std::string& text) {
  const fs::path p = tmp_dir(name);
  std::ofstream(p) << text;
  return p;
}

std::string data_mesh(const std::string& file) { return (fs::path(HEMO_DATA_DIR) / "meshes" / file).string(); }

/// What an exact plane cut must give besides closed pieces: every vertex on its own side of the
/// plane (within `tol`), and the caps (the triangles from caps_from on) in the plane, facing the
/// other piece and none folded over: the upper piece's cap faces against the normal, the lower
/// one's along it. Returns the caps' triangles.
std::vector<Triangle> expect_flat_unfolded_caps(const SurfaceMesh& cut, const std::vector<float>& side, std::size_t caps_from,
                                                const Vec3f& point, const Vec3f& normal, double tol, const std::string& what) {
  const Vec3d n = normal.cast<double>().normalized();
  auto height = [&](std::uint32_t v) { return (cut.vertices[v].cast<double>() - point.cast<double>()).dot(n); };
  std::size_t wrong_side = 0, off_plane = 0, folded = 0;
  for (std::size_t v = 0; v < cut.vertices.size(); ++v) wrong_side += side[v] * height(static_cast<std::uint32_t>(v)) < -tol;
  const std::vector<Triangle> caps(cut.triangles.begin() + static_cast<std::ptrdiff_t>(caps_from), cut.triangles.end());
  for (const Triangle& t : caps) {
    off_plane += !(std::fabs(height(t[0])) <= tol && std::fabs(height(t[1])) <= tol && std::fabs(height(t[2])) <= tol);
    const Vec3d a = cut.vertices[t[0]].cast<double>(), b = cut.vertices[t[1]].cast<double>(), c = cut.vertices[t[2]].cast<double>();
    folded += (b - a).cross(c - a).dot(n) * side[t[0]] >= 0.0;
  }
  EXPECT_EQ(wrong_side, 0u) << what << ": vertices on the other piece's side of the plane";
  EXPECT_EQ(off_plane, 0u) << what << ": cap triangles off the plane (of " << caps.size() << ")";
  EXPECT_EQ(folded, 0u) << what << ": cap triangles facing their own piece (of " << caps.size() << ")";
  return caps;
}

/// parse_scene's message for `text` (empty if it parsed).
std::string parse_error(const std::string& text) {
  apps::SceneFile sc;
  const Status s = apps::parse_scene(text, fs::path(HEMO_SCENES_DIR), sc);
  return s ? "" : s.message();
}

const char* kMinimal = R"({ "fluid": { "particle_radius": 0.002 },
  "blocks": [ { "min": [0, 0, 0], "max": [0.02, 0.02, 0.02] } ] })";

struct RunResult {
  int code;
  std::string out, err;
};

RunResult run(apps::RunOptions o) {
  std::ostringstream out, err;
  const int code = apps::run_scene_command(o, out, err);
  return {code, out.str(), err.str()};
}

}  // namespace

TEST(SceneFile, KeysMapOntoTheSettingsTheyName) {
  const std::string text = R"({
    // comments are allowed
    "description": "mapping", "duration": 0.25, "fps": 48,
    "fluid": { "solver": "dfsph", "particle_radius": 0.0015, "rest_density": 1050,
               "viscosity_model": "carreau", "carreau": { "mu0": 0.05, "n": 0.4 },
               "cfl": 1.5, "density_tolerance": 0.0005, "max_iterations": 40, "relaxation": 1.3, "projection_rescue": false, "adhesion": 2,
               "boundary_model": "short", "density_solver": "gauss_seidel", "gravity": [0, -9.81, 0],
               "domain": { "min": [-1, -1, -1], "max": [1, 1, 1], "friction": 0.2 } },
    "blocks": [ { "min": [0, 0, 0], "max": [0.03, 0.03, 0.03], "velocity": [0.1, 0, 0] } ],
    "emitters": [ { "center": [0, 0, 0.5], "velocity": [0, 0, -1], "radius": 0.01,
                    "start": 0.1, "stop": 0.2, "max_particles": 500 } ],
    "camera": { "eye": [0.3, -0.4, 0.2], "target": [0, 0, 0.05], "fov": 40, "width": 320, "height": 200 },
    "tissue": { "boundary": true, "friction": 0.4, "restitution": 0.1, "detector": "standalone",
                "parts": [ { "box": { "min": [-0.5, -0.5, -0.5], "max": [0.5, 0.5, 0.5] }, "tile": 0.25,
                             "translate": [0, 0, 0.1],
                             "motion": { "type": "oscillate", "offset": [0.01, 0, 0], "frequency": 2 } } ] }
  })";
  apps::SceneFile sc;
  const Status st = apps::parse_scene(text, fs::path(HEMO_SCENES_DIR), sc);
  ASSERT_TRUE(st.ok()) << st.message();
  const SimulationSettings& s = sc.settings;
  EXPECT_EQ(sc.description, "mapping");
  EXPECT_DOUBLE_EQ(sc.duration, 0.25);
  EXPECT_DOUBLE_EQ(sc.fps, 48.0);
  EXPECT_EQ(s.fluid.solver, SolverKind::Dfsph);
  EXPECT_FLOAT_EQ(s.fluid.particle_radius, 0.0015f);
  EXPECT_FLOAT_EQ(s.fluid.rest_density, 1050.0f);
  EXPECT_EQ(s.fluid.viscosity_model, ViscosityModel::Carreau);
  EXPECT_FLOAT_EQ(s.fluid.carreau.mu0, 0.05f);
  EXPECT_FLOAT_EQ(s.fluid.carreau.n, 0.4f);
  EXPECT_FLOAT_EQ(s.fluid.carreau.mu_inf, CarreauParameters{}.mu_inf);  // untouched default
  EXPECT_FLOAT_EQ(s.fluid.cfl, 1.5f);
  EXPECT_FLOAT_EQ(s.fluid.density_tolerance, 0.0005f);
  EXPECT_EQ(s.fluid.max_iterations, 40);
  EXPECT_FLOAT_EQ(s.fluid.relaxation, 1.3f);
  EXPECT_FALSE(s.fluid.projection_rescue);
  EXPECT_FLOAT_EQ(s.fluid.adhesion, 2.0f);
  EXPECT_EQ(s.fluid.boundary_model, BoundaryModel::Short);
  EXPECT_EQ(s.fluid.density_solver, DensitySolver::GaussSeidel);
  EXPECT_FLOAT_EQ(s.fluid.gravity.y(), -9.81f);
  EXPECT_TRUE(s.fluid.domain.enabled);
  EXPECT_FLOAT_EQ(s.fluid.domain.friction, 0.2f);
  ASSERT_EQ(sc.blocks.size(), 1u);
  EXPECT_FLOAT_EQ(sc.blocks[0].velocity.x(), 0.1f);
  ASSERT_EQ(s.emitters.size(), 1u);
  EXPECT_EQ(s.emitters[0].max_particles, 500u);
  EXPECT_DOUBLE_EQ(s.emitters[0].start, 0.1);
  EXPECT_TRUE(sc.camera.given);
  EXPECT_FLOAT_EQ(sc.camera.eye.y(), -0.4f);
  EXPECT_FLOAT_EQ(sc.camera.target.z(), 0.05f);
  EXPECT_FLOAT_EQ(sc.camera.fov_degrees, 40.0f);
  EXPECT_EQ(sc.camera.width, 320);
  EXPECT_EQ(sc.camera.height, 200);
  EXPECT_TRUE(s.tissue_boundary);
  EXPECT_FLOAT_EQ(s.friction, 0.4f);
  EXPECT_FLOAT_EQ(s.restitution, 0.1f);
  EXPECT_EQ(s.detector, DetectorKind::Standalone);
  ASSERT_EQ(sc.tissue.size(), 1u);
  EXPECT_FALSE(sc.tissue[0].closed);  // an open box
  EXPECT_GT(sc.tissue[0].rest.triangles.size(), 10u);  // tiled
  Aabb box;
  for (const Vec3f& v : sc.tissue[0].rest.vertices) box.extend(v);
  EXPECT_FLOAT_EQ(box.lo.z(), -0.4f);  // translated
  // Oscillation: at a quarter period the whole part is shifted by the offset.
  std::vector<Vec3f> at;
  sc.tissue_positions(0.125, at);
  ASSERT_EQ(at.size(), sc.tissue[0].rest.vertices.size());
  for (std::size_t v = 0; v < at.size(); ++v) EXPECT_NEAR((at[v] - sc.tissue[0].rest.vertices[v]).x(), 0.01f, 1e-6f);
  EXPECT_TRUE(sc.tissue_moves());
}

TEST(SceneFile, SquashScalesTheHeightAboutTheBottomCentre) {
  const std::string text = R"({ "fluid": { "particle_radius": 0.002 },
    "emitters": [ { "center": [0, 0, 0.3] } ],
    "tissue": { "parts": [ { "mesh": ")" + data_mesh("liver_openhelp_2052.stl") + R"(", "scale": 0.001,
                             "motion": { "type": "squash", "amplitude": 0.2, "frequency": 1 } } ] } })";
  apps::SceneFile sc;
  const Status st = apps::parse_scene(text, fs::path(HEMO_SCENES_DIR), sc);
  ASSERT_TRUE(st.ok()) << st.message();
  ASSERT_EQ(sc.tissue.size(), 1u);
  EXPECT_TRUE(sc.tissue[0].closed);
  Aabb rest, squashed;
  for (const Vec3f& v : sc.tissue[0].rest.vertices) rest.extend(v);
  std::vector<Vec3f> at;
  sc.tissue_positions(0.25, at);  // sin^2 = 1: the peak of the squash
  for (const Vec3f& v : at) squashed.extend(v);
  EXPECT_NEAR(squashed.lo.z(), rest.lo.z(), 1e-6f);  // rests on its bottom
  EXPECT_NEAR(squashed.hi.z() - squashed.lo.z(), 0.8f * (rest.hi.z() - rest.lo.z()), 1e-5f);
  EXPECT_NEAR(squashed.hi.x() - squashed.lo.x(), 1.1f * (rest.hi.x() - rest.lo.x()), 1e-5f);
}

TEST(SceneFile, BadScenesAreRejectedWithAMessageNamingTheProblem) {
  EXPECT_EQ(parse_error(kMinimal), "");
  struct Case {
    std::string text, expect;
  };
  const std::vector<Case> cases = {
      {"{ \"fluid\": { ", "not valid JSON"},
      {"[1, 2]", "expected an object, got an array"},
      {R"({ "fluid": { "particle_radius": 1e400 }, "blocks": [] })", "number overflow parsing '1e400'"},
      {R"({ "fluid": { "particle_radius": 0.002 }, "blocks": [],
           "tissue": { "parts": [ { "box": { "min": [0, 0, 0], "max": [0.1, 65536, 0.1] }, "tile": 0.02 } ] } })",
       "tissue.parts[0].tile: a tile of 0.02 m makes 9.83041e+07 triangles on this box; at most 4000000"},
      {R"({ "fluid": { "particle_radus": 0.002 }, "blocks": [] })", "unknown key 'fluid.particle_radus'"},
      {R"({ "fluid": { "particle_radius": "2mm" } })", "fluid.particle_radius: expected a number, got a string"},
      {R"({ "fluid": { "particle_radius": -1 } })", "fluid.particle_radius: -1 is out of range"},
      {R"({ "fluid": { "solver": "sph" } })", "fluid.solver: 'sph' is not wcsph, dfsph or pbf"},
      {R"({ "fluid": { "density_solver": "sor" } })", "fluid.density_solver: 'sor' is not jacobi or gauss_seidel"},
      {R"({ "fluid": { "gravity": [0, 0] } })", "fluid.gravity: expected [x, y, z]"},
      {R"({ "fluid": { "max_iterations": 2.5 } })", "fluid.max_iterations: expected a whole number"},
      {R"({ "fluid": { "relaxation": 2 } })", "fluid.relaxation: 2 is out of range"},
      {R"({ "fluid": { "particle_radius": 0.002 } })", "the scene has no blood"},
      {R"({ "blocks": [ { "min": [0, 0, 0] } ] })", "blocks[0].max: missing (required)"},
      {R"({ "blocks": [ { "min": [0, 0, 0], "max": [1, 0, 1] } ] })", "blocks[0]: min must be below max"},
      {R"({ "blocks": [ { "min": [0, 0, 0], "max": [1, 1, 1], "colour": "red" } ] })", "unknown key 'blocks[0].colour'"},
      // A block given in millimetres in a scene in metres: billions of particles, refused up front.
      {R"({ "blocks": [ { "min": [0, 0, 0], "max": [100, 100, 100] } ] })", "the blocks hold over"},
      {R"({ "fluid": { "domain": { "min": [0, 0, 0], "max": [0.01, 0.01, 0.01] } }, "blocks": [ { "min": [0, 0, 0], "max": [0.02, 0.02, 0.02] } ] })",
       "blocks[0]: lies partly outside fluid.domain"},
      {R"({ "blocks": [ { "min": [0, 0, 0], "max": [0.02, 0.02, 0.02] }, { "min": [0.01, 0.01, 0.01], "max": [0.03, 0.03, 0.03] } ] })",
       "blocks[1]: overlaps blocks[0]"},
      {R"({ "blocks": [ { "min": [0, 0, 0], "max": [0.02, 0.02, 0.02] }, { "min": [0.02, 0, 0], "max": [0.04, 0.02, 0.02] } ] })", ""},
      {R"({ "emitters": [ { "velocity": [0, 0, -1] } ] })", "emitters[0].center: missing (required)"},
      {R"({ "emitters": [ { "center": [0, 0, 0], "velocity": [0, 0, 0] } ] })", "emitter 0: center must be finite and speed"},
      {R"({ "emitters": [ { "center": [0, 0, 0], "start": 2, "stop": 1 } ] })", "emitters[0]: stop lies before start"},
      // A nozzle outside the walls: its blood would be clamped onto them at once.
      {R"({ "fluid": { "domain": { "min": [0, 0, 0], "max": [0.1, 0.1, 0.1] } }, "emitters": [ { "center": [80, 0.05, 0.05] } ] })",
       "emitter 0: center (80.000000, 0.050000, 0.050000) lies outside the domain box"},
      {R"({ "fluid": { "domain": { "min": [0, 0, 0], "max": [0.1, 0.1, 0.1] } }, "emitters": [ { "center": [0.05, 0.05, 0.05] } ] })", ""},
      // The disc is perpendicular to the default downward velocity: it reaches 0.06 along x and y.
      {R"({ "fluid": { "domain": { "min": [0, 0, 0], "max": [0.1, 0.1, 0.1] } }, "emitters": [ { "center": [0.05, 0.05, 0.05], "radius": 0.06 } ] })",
       "emitter 0: its disc of radius 0.060000 m around (0.050000, 0.050000, 0.050000) reaches outside the domain box"},
      {R"({ "fluid": { "domain": { "min": [0, 0, 0], "max": [0.1, 0.1, 0.1] } }, "emitters": [ { "center": [0.05, 0.05, 0.001], "radius": 0.04 } ] })", ""},
      {R"({ "fluid": { "kill_box": { "min": [0, 0, 0], "max": [0.1, 0.1, 0.1] } }, "emitters": [ { "center": [0.05, 0.05, -1] } ] })",
       "emitter 0: center (0.050000, 0.050000, -1.000000) lies outside the kill box"},
      {std::string(R"({ "emitters": [ { "center": [0, 0, 0] } ], "tissue": { "parts": [ { "mesh": "no_such_file.stl" } ] } })"),
       "tissue.parts[0].mesh: "},
      {R"({ "emitters": [ { "center": [0, 0, 0] } ], "tissue": { "parts": [ { } ] } })",
       "tissue.parts[0]: give either \"mesh\" (a file) or \"box\""},
      {R"({ "emitters": [ { "center": [0, 0, 0] } ], "tissue": { "detector": "fast", "parts": [] } })",
       "tissue.detector: 'fast' is not reused"},
      {R"({ "emitters": [ { "center": [0, 0, 0] } ], "tissue": { "parts": [ { "box": { "min": [0, 0, 0], "max": [1, 1, 1] }, "motion": { "type": "spin" } } ] } })",
       "tissue.parts[0].motion.type: 'spin' is not still, squash or oscillate"},
      {R"({ "emitters": [ { "center": [0, 0, 0] } ], "tissue": { "parts": [ { "box": { "min": [0, 0, 0], "max": [1, 1, 1] }, "motion": { "type": "still", "frequency": 3 } } ] } })",
       "unknown key 'tissue.parts[0].motion.frequency'"},
      {R"({ "emitters": [ { "center": [0, 0, 0] } ], "camera": { "eye": [1, 0, 0] } })", "camera: give eye and target"},
      {R"({ "emitters": [ { "center": [0, 0, 0] } ], "camera": { "eye": [0, 0, 1], "target": [0, 0, 0] } })",
       "camera.up: must not be zero or along the view direction"},
      {R"({ "emitters": [ { "center": [0, 0, 0] } ], "camera": { "width": 100000 } })", "camera.width: 100000 is out of range"},
      {R"({ "emitters": [ { "center": [0, 0, 0] } ], "tissue": { "parts": [ { "box": { "min": [0, 0, 0], "max": [1, 1, 1] }, "cut": { "point": [5, 0, 0], "normal": [1, 0, 0] } } ] } })",
       "tissue.parts[0].cut: the plane misses the part"},
      {R"({ "emitters": [ { "center": [0, 0, 0] } ], "tissue": { "parts": [ { "box": { "min": [0, 0, 0], "max": [1, 1, 1] }, "cut": { "point": [0.5, 0, 0], "normal": [0, 0, 0] } } ] } })",
       "tissue.parts[0].cut.normal: must not be zero"},
  };
  for (const Case& c : cases) {
    const std::string msg = parse_error(c.text);
    if (c.expect.empty()) {
      EXPECT_EQ(msg, "") << "scene: " << c.text;  // valid scenes: blocks that only touch, a nozzle inside the walls
    } else {
      EXPECT_NE(msg.find(c.expect), std::string::npos) << "scene: " << c.text << "\nmessage: '" << msg << "'";
    }
  }
  // A mesh path with a broken file names the file and what is wrong with it.
  const fs::path bad = write_scene("broken.obj", "v 0 0 0\nv 1 0 0\nf 1 2 7\n");
  const std::string msg = parse_error(R"({ "emitters": [ { "center": [0, 0, 0] } ], "tissue": { "parts": [ { "mesh": ")" +
                                      bad.string() + R"(" } ] } })");
  EXPECT_NE(msg.find("broken.obj"), std::string::npos) << msg;
  EXPECT_NE(msg.find("vertex 7"), std::string::npos) << msg;
}

// The count the scene reader checks a box's tiling against (before tiling it) is the count the
// tiling makes.
TEST(SceneFile, BoxTriangleCountIsTheTilingsOwn) {
  for (const float tile : {0.0f, 0.01f, 0.02f, 0.03f, 0.7f})
    for (const Vec3f& hi : {Vec3f(0.1f, 0.1f, 0.05f), Vec3f(0.257f, 0.266f, 0.253f), Vec3f(0.01f, 0.3f, 0.02f)}) {
      const Vec3f lo(-0.02f, 0.01f, 0.0f);
      EXPECT_EQ(apps::open_box_triangles(lo, lo + hi, tile), apps::open_box(lo, lo + hi, tile).triangles.size())
          << tile << " " << hi.transpose();
    }
}

// Damaged copies of every shipped scene (a changed byte, a lost or repeated span, a cut, a number
// turned extreme or into a word): each parses into settings that validate, with meshes that
// validate, or fails with a message; never a crash or a throw. The organ meshes are stood in for
// by an octahedron around the organs' middle (the cut plane passes through it), so that a parse
// takes no time. Both outcomes must occur, or the mutations test nothing.
TEST(SceneFile, DamagedScenesParseIntoValidSettingsOrFailWithAMessage) {
  const fs::path root = test::scratch_dir("damaged_scenes");
  fs::create_directories(root / "scenes");
  fs::create_directories(root / "data" / "meshes");
  SurfaceMesh octa;
  const Vec3f c(-40, 70, 120);  // mm, like the meshes
  for (const Vec3f& d : {Vec3f(1, 0, 0), Vec3f(-1, 0, 0), Vec3f(0, 1, 0), Vec3f(0, -1, 0), Vec3f(0, 0, 1), Vec3f(0, 0, -1)})
    octa.vertices.push_back(c + 60.0f * d);
  octa.triangles = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  for (const char* name : {"liver_openhelp_13070.stl", "kidney_left_openhelp.stl"})
    ASSERT_TRUE(save_stl(root / "data" / "meshes" / name, octa).ok());
  test::Mutator mutate(20261224);
  int parsed = 0, refused = 0;
  for (const auto& entry : fs::directory_iterator(HEMO_SCENES_DIR)) {
    if (entry.path().extension() != ".json") continue;
    SCOPED_TRACE(entry.path().filename().string());
    std::ifstream in(entry.path());
    const std::string valid((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    apps::SceneFile sc;
    ASSERT_TRUE(apps::parse_scene(valid, root / "scenes", sc).ok()) << "the undamaged scene must parse";
    const test::Outcomes n = test::try_damaged(mutate, valid, 600, [&](const std::string& damaged, int trial) {
      apps::SceneFile out;
      const Status st = apps::parse_scene(damaged, root / "scenes", out);
      if (!st) {
        EXPECT_FALSE(st.message().empty());
        return false;
      }
      EXPECT_TRUE(out.settings.validate().ok()) << out.settings.validate().message() << " (trial " << trial << ")";
      EXPECT_TRUE(std::isfinite(out.duration) && out.duration >= 0 && std::isfinite(out.fps) && out.fps > 0)
          << "trial " << trial;
      for (const apps::TissuePart& part : out.tissue) {
        EXPECT_TRUE(validate_mesh(part.rest).ok()) << part.name << " (trial " << trial << ")";
        if (part.cut.given) {
          EXPECT_TRUE(validate_mesh(part.cut_rest).ok()) << part.name << " cut (trial " << trial << ")";
        }
      }
      return true;
    });
    parsed += n.accepted;
    refused += n.refused;
  }
  EXPECT_GT(parsed, 0);
  EXPECT_GT(refused, 0);
}

TEST(SceneFile, ACutSplitsTheOrganIntoClosedPiecesThatKeepItsVolume) {
  SurfaceMesh liver;
  ASSERT_TRUE(load_mesh(data_mesh("liver_openhelp_2052.stl"), liver, {0.001f, true}).ok());
  ASSERT_TRUE(apps::is_closed(liver));
  std::vector<float> side;
  std::size_t caps_from = 0;
  const SurfaceMesh cut =
      apps::cut_mesh(liver, Vec3f(-0.04f, 0.07f, 0.12f), Vec3f(1, 0.3f, 0).normalized(), side, &caps_from);
  ASSERT_EQ(side.size(), cut.vertices.size());
  EXPECT_TRUE(apps::is_closed(cut));  // each piece capped
  EXPECT_GT(std::count(side.begin(), side.end(), 1.0f), 100);
  EXPECT_GT(std::count(side.begin(), side.end(), -1.0f), 100);
  // No triangle joins the two sides, and the pieces together hold the organ's volume (their caps
  // coincide with opposite orientations).
  for (const Triangle& t : cut.triangles) EXPECT_TRUE(side[t[0]] == side[t[1]] && side[t[1]] == side[t[2]]);
  EXPECT_NEAR(volume(cut), volume(liver), 1e-4 * volume(liver));
  double plus = 0.0;
  for (const Triangle& t : cut.triangles)
    if (side[t[0]] > 0)
      plus += volume_of(cut, t);
  EXPECT_GT(plus, 0.05 * volume(liver));
  EXPECT_LT(plus, 0.95 * volume(liver));
  // The caps lie in the plane, unfolded, and are made of well-shaped triangles about 1.5 of the
  // organ's mean edge long, not a fan of slivers as long as the cut is wide. Quality 4 sqrt(3) area / sum of squared
  // edges: 1 for an equilateral triangle (on the 13,070-triangle liver a fan's median was 0.10,
  // the rings' 0.70).
  const std::vector<Triangle> caps = expect_flat_unfolded_caps(cut, side, caps_from, Vec3f(-0.04f, 0.07f, 0.12f),
                                                               Vec3f(1, 0.3f, 0).normalized(), 1e-6, "the liver's cut");
  ASSERT_GT(caps.size(), 100u);
  std::vector<double> quality, longest;
  for (const Triangle& t : caps) {
    const Vec3d a = cut.vertices[t[0]].cast<double>(), b = cut.vertices[t[1]].cast<double>(),
                c = cut.vertices[t[2]].cast<double>();
    const double e2 = (b - a).squaredNorm() + (c - b).squaredNorm() + (a - c).squaredNorm();
    quality.push_back(4.0 * std::sqrt(3.0) * 0.5 * (b - a).cross(c - a).norm() / e2);
    longest.push_back(std::sqrt(std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()})));
  }
  std::sort(quality.begin(), quality.end());
  std::sort(longest.begin(), longest.end());
  double organ_edge = 0.0;  // the organ's mean edge
  for (const Triangle& t : liver.triangles) organ_edge += (liver.vertices[t[1]] - liver.vertices[t[0]]).norm();
  organ_edge /= static_cast<double>(liver.triangles.size());
  std::cout << "[ cut ] " << quality.size() << " cap triangles: quality median " << quality[quality.size() / 2]
            << ", 5% " << quality[quality.size() / 20] << "; longest edge median " << longest[longest.size() / 2]
            << " m, max " << longest.back() << " m (the organ's mean edge " << organ_edge << " m)\n";
  EXPECT_GT(quality[quality.size() / 2], 0.5);  // the fan: 0.26 here
  EXPECT_LT(longest.back(), 6.0 * organ_edge);   // the fan: 9.8 mean edges
  // An open part (a tray) is cut without a lid: only the cut's own edges could be capped, and
  // there they run from rim to rim.
  const SurfaceMesh tray = apps::open_box(Vec3f(0, 0, 0), Vec3f(0.1f, 0.1f, 0.05f), 0.01f);
  const SurfaceMesh cut_tray = apps::cut_mesh(tray, Vec3f(0.05f, 0, 0), Vec3f(1, 0, 0), side);
  EXPECT_EQ(cut_tray.triangles.size(), tray.triangles.size());
  EXPECT_FALSE(apps::is_closed(cut_tray));
}

// Cuts anywhere through every organ mesh the project ships (planes of random direction through
// random points of the organ's box): each result is closed, holds the organ's volume, has no
// triangle of zero area or with a non-finite corner, and keeps each piece on its side of the plane
// with its cap in the plane and facing the other piece, whatever shape the opening takes. (The
// earlier caps, rings scaled towards the opening's centre on a rim that zigzagged along whole
// triangles, had triangles facing their own piece in 156-183 of the ~180 cuts of each organ, and
// away from the rim, where only a fold over a C-shaped or lobed section does that, in 35-130.) Among
// these 1,000 cuts (5,000 with other seeds passed too): a rim through one vertex twice (the
// 2,052-triangle liver's cut 7), which a single cap had made non-manifold, and loops that touch
// (the gall bladder's cut 153), which the two sides had split into different simple loops, so
// that their caps differed and the pieces held 1.3e-4 more than the organ.
TEST(SceneFile, CutsAnywhereThroughEveryOrganLeaveClosedPiecesOfItsVolume) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f), n(-1.0f, 1.0f);
  std::size_t cuts = 0, capped = 0;
  for (const char* file : {"liver_openhelp_2052.stl", "liver_openhelp_4410.stl", "liver_openhelp_13070.stl",
                           "kidney_left_openhelp.stl", "gallbladder_lapgym.stl"}) {
    SCOPED_TRACE(file);
    SurfaceMesh organ;
    ASSERT_TRUE(load_mesh(data_mesh(file), organ, {0.001f, true}).ok());
    if (!apps::is_closed(organ)) continue;  // only closed organs are capped
    Aabb box;
    for (const Vec3f& v : organ.vertices) box.extend(v);
    for (int k = 0; k < 200; ++k) {
      const Vec3f point = box.lo + Vec3f(u(rng), u(rng), u(rng)).cwiseProduct(box.hi - box.lo);
      Vec3f normal(n(rng), n(rng), n(rng));
      if (normal.norm() < 0.1f) continue;
      std::vector<float> side;
      std::size_t caps_from = 0;
      const SurfaceMesh cut = apps::cut_mesh(organ, point, normal.normalized(), side, &caps_from);
      ++cuts;
      ASSERT_EQ(side.size(), cut.vertices.size());
      capped += !expect_flat_unfolded_caps(cut, side, caps_from, point, normal.normalized(), 2e-6 * (box.hi - box.lo).norm(),
                                           std::string(file) + " cut " + std::to_string(k))
                     .empty();
      EXPECT_TRUE(apps::is_closed(cut)) << "cut " << k;
      EXPECT_NEAR(volume(cut), volume(organ), 1e-4 * volume(organ)) << "cut " << k;
      for (const Triangle& t : cut.triangles) {
        const Vec3f &a = cut.vertices[t[0]], &b = cut.vertices[t[1]], &c = cut.vertices[t[2]];
        ASSERT_TRUE(a.allFinite() && b.allFinite() && c.allFinite()) << "cut " << k;
        ASSERT_GT((b - a).cross(c - a).norm(), 0.0f) << "cut " << k << ": a triangle of zero area";
      }
    }
  }
  EXPECT_GE(cuts, 30u);
  EXPECT_GE(capped, 10u) << "most planes through the box meet the organ";
}

TEST(RunCli, BloodStaysOutOfAnOrganCutAndOpenedDuringThePour) {
  // The liver is cut while blood pours onto it, and its pieces are drawn 6 mm apart over 0.1 s:
  // a new triangle list mid-run, then fast-moving cut faces; the ray-parity check sees the pieces.
  const fs::path scene = write_scene("cut.json", R"({ "fluid": { "solver": "dfsph", "particle_radius": 0.0015, "cfl": 2,
      "domain": { "min": [-0.171, -0.063, 0.036], "max": [0.092, 0.209, 0.292] } },
    "emitters": [ { "center": [0.0163, 0.1356, 0.24], "velocity": [0, 0, -0.6], "radius": 0.009, "max_particles": 3000 } ],
    "tissue": { "boundary": true, "parts": [
      { "mesh": ")" + data_mesh("liver_openhelp_2052.stl") + R"(", "scale": 0.001,
        "cut": { "time": 0.1, "point": [0.0, 0.13, 0.12], "normal": [1, 0.2, 0], "gap": 0.006, "opening": 0.1 } },
      { "box": { "min": [-0.168, -0.060, 0.039], "max": [0.089, 0.206, 0.292] }, "tile": 0.02 } ] } })");
  apps::RunOptions o;
  o.scene = scene.string();
  o.out_dir = tmp_dir("out_cut").string();
  o.overwrite = true;
  o.seconds = 0.35;
  o.fps = 20;
  const RunResult r = run(o);
  EXPECT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("cuts 1"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("inside liver_openhelp_2052.stl: 0 particles"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("(1 closed)"), std::string::npos) << r.out;  // the pieces are closed too
  // The boundary's samples and volumes are reported (the cut's caps are sampled by their area).
  EXPECT_NE(r.out.find("  boundary         "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(" summed, "), std::string::npos) << r.out;
}

TEST(RunCli, EveryShippedSceneRunsAShortWhileWithNoBloodInsideTissue) {
  std::size_t scenes = 0;
  for (const fs::directory_entry& e : fs::directory_iterator(HEMO_SCENES_DIR)) {
    if (e.path().extension() != ".json") continue;
    ++scenes;
    apps::SceneFile sc;
    const Status st = apps::load_scene(e.path(), sc);
    ASSERT_TRUE(st.ok()) << st.message();
    apps::RunOptions o;
    o.scene = e.path().string();
    o.out_dir = tmp_dir("out_" + e.path().stem().string()).string();
    o.overwrite = true;
    o.seconds = 0.1;
    o.fps = 20;
    o.surface = o.images = true;
    const RunResult r = run(o);
    EXPECT_EQ(r.code, 0) << e.path() << "\n" << r.out << r.err;
    EXPECT_NE(r.out.find("frames           3 in"), std::string::npos) << r.out;
    EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / "blood.pvd"));
    EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / "blood_0002.vtp"));
    EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / "blood_surface_0002.vtp"));
    EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / "blood_surface.pvd"));
    EXPECT_GT(fs::file_size(fs::path(o.out_dir) / "frame_0002.png"), 1000u);
    // summary.json holds the run's figures for tools.
    std::ifstream js(fs::path(o.out_dir) / "summary.json");
    std::stringstream text;
    text << js.rdbuf();
    EXPECT_NE(text.str().find("\"real_time_factor\""), std::string::npos) << text.str();
    EXPECT_NE(text.str().find("\"frames\": 3"), std::string::npos) << text.str();
    EXPECT_NE(text.str().find("\"frames_with_blood_inside\": 0"), std::string::npos) << text.str();
    EXPECT_EQ(text.str().find("\"volumes_summed_per_step\"") != std::string::npos, sc.settings.tissue_boundary)
        << "the boundary's figures, where the tissue is a boundary: " << text.str();
    // What the response did, in both (the printed line only where there is tissue).
    EXPECT_NE(text.str().find("\"response_unresolved\""), std::string::npos) << text.str();
    EXPECT_EQ(r.out.find("  contacts         ") != std::string::npos, !sc.tissue.empty()) << r.out;
    // The copy beside the frames loads from there (its mesh paths were made absolute).
    apps::SceneFile again;
    const Status copied = apps::load_scene(fs::path(o.out_dir) / "scene.json", again);
    EXPECT_TRUE(copied.ok()) << copied.message();
    EXPECT_EQ(again.tissue.size(), sc.tissue.size());
    EXPECT_EQ(fs::exists(fs::path(o.out_dir) / "tissue.pvd"), !sc.tissue.empty());
    for (const apps::TissuePart& p : sc.tissue) {
      if (p.closed) {
        EXPECT_NE(r.out.find("inside " + p.name + ": 0 particles"), std::string::npos) << r.out;
      }
    }
  }
  EXPECT_GE(scenes, 3u);
}

TEST(RunCli, RefusesBloodStartingInsideTissueAndANonEmptyFolder) {
  // A block inside a closed organ: the run stops before the first step.
  const fs::path inside = write_scene("inside.json", R"({ "fluid": { "particle_radius": 0.002 },
    "blocks": [ { "min": [-0.03, 0.06, 0.1], "max": [-0.01, 0.08, 0.12] } ],
    "tissue": { "parts": [ { "mesh": ")" + data_mesh("liver_openhelp_2052.stl") + R"(", "scale": 0.001 } ] } })");
  apps::RunOptions o;
  o.scene = inside.string();
  o.out_dir = tmp_dir("out_inside").string();
  o.overwrite = true;
  RunResult r = run(o);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("particles inside a closed tissue part at the start"), std::string::npos) << r.err;

  const fs::path ok = write_scene("ok.json", kMinimal);
  const fs::path dir = tmp_dir("out_kept");
  fs::create_directories(dir);
  std::ofstream(dir / "mine.txt") << "keep me";
  o.scene = ok.string();
  o.out_dir = dir.string();
  o.overwrite = false;
  r = run(o);
  EXPECT_EQ(r.code, 2);
  std::ifstream in(dir / "mine.txt");
  std::string kept;
  std::getline(in, kept);
  EXPECT_EQ(kept, "keep me");
  EXPECT_FALSE(fs::exists(dir / "blood.pvd"));

  o.scene = (fs::temp_directory_path() / "no_such_scene.json").string();
  r = run(o);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("cannot open the file"), std::string::npos) << r.err;
}
