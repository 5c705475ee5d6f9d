// hemo: the command-line tool. Subcommands: demo, bench nnps, bench collision, detect.
#include <CLI/CLI.hpp>
#include <iostream>

#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Hemo: real-time SPH bleeding simulation with blood-tissue collision detection"};
  app.require_subcommand(1);

  hemo::apps::DemoOptions demo;
  auto* demo_cmd = app.add_subcommand("demo", "Run the main demo and write ParaView frames");
  demo_cmd->add_option("--out", demo.out_dir, "Output folder")->capture_default_str();
  demo_cmd->add_flag("--overwrite", demo.overwrite, "Replace files in a non-empty output folder");
  demo_cmd->add_option("--seconds", demo.seconds, "Simulated time (s)")
      ->check(CLI::Range(0.0, 600.0))->capture_default_str();
  demo_cmd->add_option("--fps", demo.fps, "Frames written per simulated second")
      ->check(CLI::Range(1.0, 1000.0))->capture_default_str();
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

  CLI11_PARSE(app, argc, argv);
  if (demo_cmd->parsed()) return hemo::apps::demo_column(demo, std::cout, std::cerr);
  if (nnps_cmd->parsed()) return hemo::apps::bench_nnps(nnps, std::cout, std::cerr);
  return 2;
}
