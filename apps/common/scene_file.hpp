#pragma once
/// Scene files (JSON) for `hemo run`: the fluid's settings, blocks of blood and nozzles, the
/// tissue (meshes and primitive boxes, each with a scripted motion standing in for a host's
/// soft-body model) and how long to run. Every key is checked: an unknown or misspelt key, a
/// wrong type or an out-of-range value is an error that names it. Format: README "Scene files".
#include <filesystem>
#include <string>
#include <vector>

#include "hemo/simulation.hpp"
#include "plane_cut.hpp"

namespace hemo::apps {

/// How a tissue part moves (positions at time t from its rest positions).
struct PartMotion {
  enum class Kind { Still, Squash, Oscillate };
  Kind kind = Kind::Still;
  /// Squash: height about `center` scaled by 1 - A sin^2(2 pi f t), width by 1 + A/2 sin^2
  /// (roughly volume-preserving); `center` defaults to the part's bottom centre.
  float amplitude = 0.0f;
  bool has_center = false;
  Vec3f center{0, 0, 0};
  /// Oscillate: rigid translation by `offset` sin(2 pi f t).
  Vec3f offset{0, 0, 0};
  float frequency = 0.0f;  ///< Hz
};

/// A cut through a part (a topology change mid-run): at `time` the part's triangles are split
/// between the two sides of the plane, each side's opening is capped, and the two pieces are then
/// drawn apart by `gap` along the normal over `opening` seconds (see cut_mesh).
struct PartCut {
  bool given = false;
  double time = 0.0;   ///< s; the run applies it at the first frame that starts at or after it
  Vec3f point{0, 0, 0}, normal{0, 0, 1};
  float gap = 0.0f;    ///< m
  double opening = 0.1;  ///< s
};

struct TissuePart {
  std::string name;    ///< for messages and the summary (the mesh file's name, or "box")
  SurfaceMesh rest;    ///< m
  PartMotion motion;
  bool closed = false; ///< every edge shared by exactly two triangles: an inside test applies
  PartCut cut;
  SurfaceMesh cut_rest;         ///< the pieces after the cut, at rest, not yet drawn apart
  std::vector<float> cut_side;  ///< per cut_rest vertex: +1 or -1, the side of the plane
  bool cut_closed = false;
  bool is_cut(double t) const { return cut.given && t >= cut.time; }
  /// The part's triangles at time t: before or after its cut.
  const SurfaceMesh& mesh_at(double t) const { return is_cut(t) ? cut_rest : rest; }
  bool closed_at(double t) const { return is_cut(t) ? cut_closed : closed; }
  /// Positions at time t (s) of the vertices of mesh_at(topology_t) (default: t itself; a frame
  /// that ends after a cut still moves the triangles it started with).
  void positions(double t, std::vector<Vec3f>& out, double topology_t = -1.0) const;
};

struct FluidBlock {
  Vec3f lo{0, 0, 0}, hi{0, 0, 0}, velocity{0, 0, 0};
};

/// Where `hemo run --images` looks from (default: framing the fluid's domain, see render.hpp).
struct SceneCamera {
  bool given = false;  ///< eye and target set by the scene
  Vec3f eye{0, 0, 0}, target{0, 0, 0}, up{0, 0, 1};
  float fov_degrees = 35.0f;
  int width = 960, height = 720;
};

struct SceneFile {
  std::string description;
  SceneCamera camera;
  double duration = 1.0;  ///< simulated seconds
  double fps = 30.0;      ///< frames written per simulated second
  SimulationSettings settings;
  std::vector<FluidBlock> blocks;
  std::vector<TissuePart> tissue;
  /// The parts as one surface (the simulation's tissue) at time t (before or after cuts):
  /// vertices and triangles in part order.
  SurfaceMesh combined_rest(double t = 0.0) const;
  /// Positions of the combined surface at time t, with the triangles of topology_t (default t).
  void tissue_positions(double t, std::vector<Vec3f>& out, double topology_t = -1.0) const;
  bool tissue_moves() const;
  /// Cuts that take effect in (t0, t1]: the surface's topology changes.
  bool cut_between(double t0, double t1) const;
};

/// Most particles a scene may ask for (blocks and nozzles together).
constexpr std::size_t kMaxSceneParticles = 20'000'000;
/// Most triangles a box part may be tiled into (the full liver has 30,726).
constexpr std::size_t kMaxBoxTriangles = 4'000'000;

/// Reads and checks a scene file; mesh paths are relative to the file's folder. The message names
/// the file and, for a bad value, its key path (e.g. `fluid.particle_radius`).
Status load_scene(const std::filesystem::path& file, SceneFile& out);
/// The same from text already read (base_dir resolves mesh paths).
Status parse_scene(const std::string& text, const std::filesystem::path& base_dir, SceneFile& out);

/// Writes the scene file `scene` (already loaded once) to `copy` with its mesh paths made absolute,
/// so that the copy beside a run's frames runs again from anywhere (comments are dropped).
Status write_resolved_scene(const std::filesystem::path& scene, const std::filesystem::path& copy);

/// Whether every edge of the mesh is shared by exactly two triangles.
bool is_closed(const SurfaceMesh& mesh);

}  // namespace hemo::apps
