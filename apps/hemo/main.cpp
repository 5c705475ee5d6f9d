// hemo: the command-line tool. Subcommands: demo, run, bench nnps / collision / realtime, detect, validate.
#include <CLI/CLI.hpp>
#include <iostream>

#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Hemo: real-time SPH bleeding simulation with blood-tissue collision detection", "hemo"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "hemo " HEMO_VERSION);

  hemo::apps::DemoOptions demo;
  auto* demo_cmd = app.add_subcommand("demo", "Run the main demo and write ParaView frames");
  demo_cmd->add_option("--scene", demo.scene, "liver (blood poured on the deforming liver) or column")
      ->check(CLI::IsMember({"liver", "column"}))->capture_default_str();
  demo_cmd->add_option("--out", demo.out_dir, "Output folder")->capture_default_str();
  demo_cmd->add_flag("--overwrite", demo.overwrite, "Replace files in a non-empty output folder");
  demo_cmd->add_option("--seconds", demo.seconds, "Simulated time (s)")
      ->check(CLI::Range(0.0, 600.0))->capture_default_str();
  demo_cmd->add_option("--fps", demo.fps, "Frames written per simulated second")
      ->check(CLI::Range(1.0, 1000.0))->capture_default_str();
  demo_cmd->add_flag("--images", demo.images, "Liver scene: also write a rendered picture of every frame (frame_NNNN.png)");
  demo_cmd->add_option("--threads", demo.threads, "OpenMP threads (0 = all)")
      ->check(CLI::Range(0, 1024));

  auto* bench = app.add_subcommand("bench", "Benchmarks");
  bench->require_subcommand(1);
  hemo::apps::NnpsBenchOptions nnps;
  auto* nnps_cmd = bench->add_subcommand("nnps", "Grid build + neighbour query, and one SPH step");
  nnps_cmd->add_flag("--json", nnps.json, "Print a JSON array instead of a markdown table");
  nnps_cmd->add_option("--sizes", nnps.sizes, "Particle counts")->capture_default_str();
  nnps_cmd->add_option("--threads", nnps.threads, "Thread counts")->capture_default_str();
  nnps_cmd->add_option("--min-seconds", nnps.min_seconds, "Minimum time per measurement")
      ->check(CLI::Range(0.0, 60.0));

  hemo::apps::CollisionBenchOptions col;
  auto* col_cmd = bench->add_subcommand("collision", "The paper's collision tables, every detector side by side");
  col_cmd->add_flag("--json", col.json, "Print a JSON array instead of a markdown table");
  col_cmd->add_option("--min-seconds", col.min_seconds, "Minimum time per measurement")
      ->check(CLI::Range(0.0, 60.0));
  col_cmd->add_option("--threads", col.threads, "OpenMP threads (0 = all)")->check(CLI::Range(0, 1024));
  bool no_scaling = false;
  col_cmd->add_flag("--no-scaling", no_scaling, "Skip the 100k / 1M particle rows");

  hemo::apps::RealtimeBenchOptions rt;
  auto* rt_cmd = bench->add_subcommand("realtime", "Blood on the squashed 13,070-triangle liver: real-time factor");
  rt_cmd->add_option("--solver", rt.solver, "pbf (CFL 4, steps of at most 1/240 s, at most 4 projections, relaxation 1.2 unless set), dfsph or wcsph")->check(CLI::IsMember({"dfsph", "pbf", "wcsph"}))->capture_default_str();
  rt_cmd->add_option("--max-dt", rt.max_dt, "Longest time step (s; 0 = the scene's)")->check(CLI::Range(0.0, 0.1));
  rt_cmd->add_option("--iterations", rt.iterations, "Cap of the density solver's iterations (0 = the scene's)")
      ->check(CLI::Range(0, 1000));
  rt_cmd->add_option("--max-tissue-motion", rt.max_tissue_motion,
                     "Tissue vertices move at most this many particle radii per step (0 = the default 1)")
      ->check(CLI::Range(0.0, 100.0));
  rt_cmd->add_option("--tolerance", rt.tolerance, "Density tolerance (mean compression; 0 = the scene's)")->check(CLI::Range(0.0, 0.1));
  rt_cmd->add_option("--relaxation", rt.relaxation, "PBF's over-relaxation of its projections (0 = the benchmark's 1.2; 1 = plain Jacobi)")
      ->check(CLI::Range(0.0, 1.999));
  rt_cmd->add_option("--particles", rt.particles, "Blood particles")->check(CLI::Range(100, 1000000))->capture_default_str();
  rt_cmd->add_option("--seconds", rt.seconds, "Simulated time")->check(CLI::Range(0.01, 60.0))->capture_default_str();
  rt_cmd->add_option("--adhesion", rt.adhesion, "Akinci adhesion beta")->check(CLI::Range(0.0, 1000.0));
  rt_cmd->add_option("--surface-tension", rt.surface_tension, "Akinci surface tension gamma")->check(CLI::Range(0.0, 1000.0));
  rt_cmd->add_option("--viscosity", rt.viscosity, "newtonian (3.5 mPa s) or carreau (Cho & Kensey blood)")
      ->check(CLI::IsMember({"newtonian", "carreau"}))
      ->capture_default_str();
  rt_cmd->add_option("--squash", rt.squash, "Relative amplitude of the liver's 3 Hz squash (0: still)")
      ->check(CLI::Range(0.0, 0.3))->capture_default_str();
  bool rt_no_boundary = false;
  rt_cmd->add_flag("--no-boundary", rt_no_boundary, "Collision response only (tissue not an SPH boundary)");
  rt_cmd->add_option("--boundary-model", rt.boundary_model,
                     "akinci (one layer of samples, the fluid's kernel) or short (hydrostatic walls, 1.4-2.3x the step's cost)")
      ->check(CLI::IsMember({"akinci", "short"}))
      ->capture_default_str();
  rt_cmd->add_option("--density-solver", rt.density_solver, "DFSPH's density solver: jacobi (parallel) or gauss_seidel (serial)")
      ->check(CLI::IsMember({"jacobi", "gauss_seidel"}))
      ->capture_default_str();
  rt_cmd->add_option("--cfl", rt.cfl, "CFL number: dt <= cfl d / v_max (pbf: 4; else the solver's default 0.4; DFSPH stays stable well above 1)")
      ->check(CLI::Range(0.01, 4.0));
  rt_cmd->add_option("--repeat", rt.repeat, "Runs, each from a fresh scene: the timings' medians, every run's real-time factor")
      ->check(CLI::Range(1, 100))->capture_default_str();
  rt_cmd->add_flag("--json", rt.json, "Print a JSON array instead of a markdown table");
  rt_cmd->add_option("--threads", rt.threads, "OpenMP threads (0 = all)")->check(CLI::Range(0, 1024));

  hemo::apps::DetectOptions det;
  auto* det_cmd = app.add_subcommand("detect", "Contacts between particles and a triangle mesh, as CSV");
  det_cmd->add_option("--mesh", det.mesh, "Triangle mesh (OBJ, STL or PLY) at the end of the step")->required();
  det_cmd->add_option("--particles", det.particles,
                      "CSV with header x,y,z or x,y,z,x_prev,y_prev,z_prev")->required();
  det_cmd->add_option("--radius", det.radius, "Particle radius R (mesh units)")->required();
  det_cmd->add_option("--mesh-prev", det.mesh_prev, "Same triangles at the previous vertex positions");
  det_cmd->add_option("--support", det.support, "SPH kernel support h sizing the grid (default 4R)");
  det_cmd->add_option("--detector", det.detector, "reused, paper, standalone or brute")->capture_default_str();
  det_cmd->add_option("--out", det.out, "Output CSV (default: standard output)");
  det_cmd->add_option("--threads", det.threads, "OpenMP threads (0 = all)")->check(CLI::Range(0, 1024));

  hemo::apps::RunOptions run;
  auto* run_cmd = app.add_subcommand("run", "Run a scene file (JSON) and write ParaView frames");
  run_cmd->add_option("scene", run.scene, "Scene file (see scenes/ and the README)")->required()->check(CLI::ExistingFile);
  run_cmd->add_option("--out", run.out_dir, "Output folder (default: out/<scene name>)");
  run_cmd->add_flag("--overwrite", run.overwrite, "Replace files in a non-empty output folder");
  run_cmd->add_option("--seconds", run.seconds, "Simulated time, replacing the scene's duration")
      ->check(CLI::Range(0.0, 3600.0));
  run_cmd->add_option("--fps", run.fps, "Frames per simulated second, replacing the scene's")
      ->check(CLI::Range(1.0, 1000.0));
  run_cmd->add_flag("--surface", run.surface, "Also write the blood's surface (blood_surface_NNNN.vtp)");
  run_cmd->add_flag("--images", run.images, "Also write a rendered picture of every frame (frame_NNNN.png)");
  run_cmd->add_option("--threads", run.threads, "OpenMP threads (0 = all)")->check(CLI::Range(0, 1024));

  hemo::apps::ValidateOptions val;
  auto* val_cmd = app.add_subcommand("validate", "Physical validation cases: report.md, PNG plots and CSV series");
  val_cmd->add_option("--out", val.out_dir, "Output folder")->capture_default_str();
  val_cmd->add_flag("--overwrite", val.overwrite, "Replace files in a non-empty output folder");
  val_cmd->add_flag("--quick", val.quick, "Smaller resolutions");
  val_cmd->add_option("--dfsph-cfl", val.dfsph_cfl, "CFL number of every DFSPH and PBF run (default 0.4)")
      ->check(CLI::Range(0.01, 4.0));
  val_cmd->add_option("--relaxation", val.relaxation, "Over-relaxation of every PBF run's projections (default 1: plain Jacobi)")
      ->check(CLI::Range(0.01, 1.999));
  val_cmd->add_option("--max-dt", val.max_dt, "Longest time step of every DFSPH and PBF run (s; default 0.002)")
      ->check(CLI::Range(1e-5, 0.1));
  val_cmd->add_option("--iterations", val.iterations, "Cap of every DFSPH and PBF run's density solver (2..1000; default 100)")
      ->check(CLI::Range(2, 1000));
  val_cmd->add_flag("--pairs-at-start", val.pairs_at_start,
                    "Every PBF run's projections read the pairs listed at the step's start, as bench realtime's (default: at the predicted positions)");
  val_cmd->add_option("--cases", val.cases, "Which cases run, comma-separated: tank, dam_break, plate (default: all)")
      ->delimiter(',');
  val_cmd->add_option("--dam-resolutions", val.dam_resolutions,
                      "The dam break's particles per column width, comma-separated and increasing (8..96; default 32,40)")
      ->delimiter(',');
  val_cmd->add_option("--threads", val.threads, "OpenMP threads (0 = all)")->check(CLI::Range(0, 1024));

  if (argc == 1) {  // no command at all: what there is to run
    std::cout << app.help();
    return 0;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // A word that names no command (`hemo frobnicate`, `hemo bench foo`) is named as such, with
    // the commands there are, instead of CLI11's "A subcommand is required".
    // `hemo bench` alone names the benchmarks; an option before any command (`hemo --threads 2`)
    // is said to be a command's.
    for (CLI::App* level : {&app, bench}) {
      if (level == bench && !bench->parsed()) continue;
      if (!level->get_subcommands().empty()) continue;  // one was chosen: the error is its own
      const std::vector<std::string> rest = level->remaining();
      const bool word = !rest.empty() && !rest.front().empty() && rest.front()[0] != '-';
      const bool option = !rest.empty() && !word;
      if (!word && !option && !(level == bench && rest.empty())) continue;
      std::string names;
      for (const CLI::App* c : level->get_subcommands([](CLI::App*) { return true; }))
        names += (names.empty() ? "" : ", ") + c->get_name();
      const std::string who = level == bench ? "hemo bench" : "hemo";
      if (word) std::cerr << who << ": unknown command '" << rest.front() << "' (" << names << ")\n";
      else if (option)
        std::cerr << who << ": option '" << rest.front() << "' before a command: options follow the command they are for ("
                  << names << ")\n";
      else std::cerr << who << ": which one? (" << names << ")\n";
      std::cerr << "Run with --help for more information.\n";
      return 2;
    }
    return app.exit(e);
  }
  rt.boundary = !rt_no_boundary;
  if (rt_cmd->parsed()) return hemo::apps::bench_realtime(rt, std::cout, std::cerr);
  if (run_cmd->parsed()) return hemo::apps::run_scene_command(run, std::cout, std::cerr);
  if (val_cmd->parsed()) return hemo::apps::validate_command(val, std::cout, std::cerr);
  if (det_cmd->parsed()) return hemo::apps::detect_command(det, std::cout, std::cerr);
  col.scaling = !no_scaling;
  if (col_cmd->parsed()) return hemo::apps::bench_collision(col, std::cout, std::cerr);
  if (demo_cmd->parsed())
    return demo.scene == "column" ? hemo::apps::demo_column(demo, std::cout, std::cerr)
                                  : hemo::apps::demo_liver(demo, std::cout, std::cerr);
  if (nnps_cmd->parsed()) return hemo::apps::bench_nnps(nnps, std::cout, std::cerr);
  return 2;
}
