#pragma once
/// The CLI's commands as plain functions (so tests can call them): each returns a process exit
/// code and prints results to `out`, diagnostics to `err`.
#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

namespace hemo::apps {

double median(std::vector<double> v);

struct NnpsBenchOptions {
  std::vector<std::size_t> sizes{4800, 100000, 1000000};
  std::vector<int> threads{1, 2};
  double min_seconds = 0.5;  ///< per measurement, at least 3 repetitions
  bool json = false;
};
int bench_nnps(const NnpsBenchOptions& o, std::ostream& out, std::ostream& err);

struct DemoOptions {
  std::string scene = "liver";  ///< liver (pour onto the deforming liver) or column (dam break)
  std::string out_dir = "out/demo";
  bool overwrite = false;
  double seconds = 2.0;   ///< simulated time
  double fps = 30.0;      ///< frames written per simulated second
  bool images = false;    ///< liver scene: also a rendered picture per frame (frame_NNNN.png)
  int threads = 0;
};
int demo_column(const DemoOptions& o, std::ostream& out, std::ostream& err);
int demo_liver(const DemoOptions& o, std::ostream& out, std::ostream& err);

struct ValidateOptions {
  std::string out_dir = "out/validate";
  bool overwrite = false;
  bool quick = false;  ///< smaller resolutions (test-suite size)
  int threads = 0;
  float dfsph_cfl = 0.0f;  ///< > 0: the implicit solvers' (DFSPH, PBF) CFL number (else FluidSettings' default)
  float relaxation = 0.0f;  ///< > 0: PBF's FluidSettings::relaxation (else the default, 1)
  float max_dt = 0.0f;      ///< > 0: the implicit solvers' FluidSettings::max_time_step (else 2 ms)
  int iterations = 0;       ///< > 0: the implicit solvers' FluidSettings::max_iterations (else 100)
  bool pairs_at_start = false;  ///< PBF's projections read the pairs listed at the step's start (bench realtime's)
  /// Which case groups run: "tank", "dam_break", "plate" (the drop, the underside films and the
  /// Carreau drop); empty: all. The exit status is that of the checks run.
  std::vector<std::string> cases;
  /// The dam break's resolutions (particles per column width a), increasing: the implicit solvers
  /// run at each, WCSPH at the first; each run after the first is checked closer to the
  /// experiment than the one before it.
  std::vector<int> dam_resolutions{32, 40};
};
/// Why `o`'s case list or dam break resolutions are not valid, or empty.
std::string validate_options_problem(const ValidateOptions& o);
/// Runs the validation cases, writes report.md and CSV series; exit 0 only if every check passes.
int validate_command(const ValidateOptions& o, std::ostream& out, std::ostream& err);

}  // namespace hemo::apps

namespace hemo::apps {

struct CollisionBenchOptions {
  bool json = false;
  bool scaling = true;        ///< add the 100k / 1M particle rows against the full and subdivided liver
  double min_seconds = 0.3;   ///< per measurement, at least 5 calls
  int threads = 0;
};
int bench_collision(const CollisionBenchOptions& o, std::ostream& out, std::ostream& err);

struct RealtimeBenchOptions {
  /// pbf takes cfl 4, max_dt 1/240 s, 4 iterations and relaxation 1.2 unless they are given.
  std::string solver = "pbf";
  std::size_t particles = 8100;
  double seconds = 1.0;        ///< simulated time
  float adhesion = 0.0f, surface_tension = 0.0f;
  bool boundary = true;  ///< tissue as SPH boundary (else collision response alone)
  float squash = 0.12f;  ///< relative amplitude of the liver's 3 Hz squash (0: still)
  std::string viscosity = "newtonian";  ///< newtonian (3.5 mPa s) or carreau
  std::string boundary_model = "akinci";  ///< akinci or short (FluidSettings::boundary_model)
  std::string density_solver = "jacobi";  ///< jacobi or gauss_seidel (FluidSettings::density_solver)
  float cfl = 0.0f;      ///< > 0: FluidSettings::cfl (else the solver's default)
  float max_dt = 0.0f;   ///< > 0: FluidSettings::max_time_step
  int iterations = 0;    ///< > 0: FluidSettings::max_iterations
  float tolerance = 0.0f;  ///< > 0: FluidSettings::density_tolerance
  float relaxation = 0.0f;  ///< > 0: FluidSettings::relaxation (PBF's over-relaxation)
  float max_tissue_motion = 0.0f;  ///< > 0: SimulationSettings::max_tissue_motion
  int repeat = 1;  ///< runs from a fresh scene; the timings' medians are reported
  bool json = false;
  int threads = 0;
};
int bench_realtime(const RealtimeBenchOptions& o, std::ostream& out, std::ostream& err);

struct DetectOptions {
  std::string mesh, mesh_prev, particles, out;
  double radius = 0.0;
  double support = 0.0;  ///< 0 = 4 R
  std::string detector = "reused";
  int threads = 0;
};
int detect_command(const DetectOptions& o, std::ostream& out, std::ostream& err);

struct RunOptions {
  std::string scene;       ///< scene file (JSON; scene_file.hpp)
  std::string out_dir;     ///< empty: out/<scene file's stem>
  bool overwrite = false;
  double seconds = -1.0;   ///< >= 0: replaces the scene's duration
  double fps = 0.0;        ///< > 0: replaces the scene's frame rate
  bool surface = false;    ///< also write the blood's reconstructed surface (blood_surface_NNNN.vtp)
  bool images = false;     ///< also write a rendered picture of every frame (frame_NNNN.png)
  int threads = 0;
};
/// Runs a scene file, writes ParaView frames of blood and tissue; exit 1 if a particle ends a
/// frame inside a closed tissue part or becomes non-finite, 2 for a bad scene or folder.
int run_scene_command(const RunOptions& o, std::ostream& out, std::ostream& err);

}  // namespace hemo::apps
