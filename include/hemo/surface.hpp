#pragma once
/// Soft-tissue surfaces: triangle meshes whose vertex positions the host updates every step,
/// from whatever model it runs (mass-spring, FEM, PBD, or just positions). Topology may change
/// between any two steps (cutting): what is derived from it is remade by the update that changes it.
#include <array>
#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

#include "hemo/status.hpp"
#include "hemo/types.hpp"

namespace hemo {

using Triangle = std::array<std::uint32_t, 3>;

/// Plain mesh data: #V vertices (m) and #F triangles (0-based vertex indices).
struct SurfaceMesh {
  std::vector<Vec3f> vertices;
  std::vector<Triangle> triangles;
};

struct MeshLoadOptions {
  float scale = 1.0f;  ///< multiplies coordinates, e.g. 0.001 for a mesh in millimetres
  bool weld = true;    ///< merge bit-identical vertices (STL stores each corner separately)
};

/// Reads OBJ, STL (binary or ASCII) or PLY (ASCII or binary little-endian), chosen by extension.
/// Fails with a message naming the file and the problem for unreadable, malformed or empty
/// files, non-finite coordinates and out-of-range indices.
Status load_mesh(const std::filesystem::path& path, SurfaceMesh& out, const MeshLoadOptions& options = {});
/// Writes binary STL (for tests and tools).
Status save_stl(const std::filesystem::path& path, const SurfaceMesh& mesh);

/// Largest vertex coordinate a surface accepts (m), as for particles in `hemo detect`: beyond it
/// a triangle's squared sizes overflow single precision.
inline constexpr float kMaxCoordinate = 1e30f;
/// Finite, and no coordinate beyond kMaxCoordinate.
inline bool usable_position(const Vec3f& v) { return v.allFinite() && v.cwiseAbs().maxCoeff() <= kMaxCoordinate; }

/// Checks indices and coordinates (usable_position); the message names the first problem.
Status validate_mesh(const SurfaceMesh& mesh);

class TissueSurface {
 public:
  /// New topology and positions; previous positions = current (no motion in the next step),
  /// unless `previous` (same length as mesh.vertices) is given: use that after a cut so the
  /// motion over the step is still known.
  Status set_mesh(SurfaceMesh mesh, std::span<const Vec3f> previous = {});
  /// Next step's positions, same vertex count: current becomes previous.
  Status set_positions(std::span<const Vec3f> current);

  std::span<const Vec3f> vertices() const { return current_; }
  std::span<const Vec3f> previous_vertices() const { return previous_; }
  std::span<const Triangle> triangles() const { return triangles_; }
  /// Whether the previous positions equal the current ones (no motion over the step).
  bool still() const { return still_; }
  std::size_t triangle_count() const { return triangles_.size(); }

  /// Changed by every set_mesh: what was derived from the triangle list is stale. Versions are
  /// unique in the process (no two surfaces, and no two states of one, share one; a copy shares
  /// its original's until either changes), so a cache keyed by one cannot be stale.
  std::uint64_t topology_version() const { return topology_version_; }
  /// Changed whenever the current positions change (set_mesh, or set_positions with moved
  /// vertices): what was derived from the shape (e.g. boundary volumes, plane data) is stale.
  /// Unique in the process, like topology_version().
  std::uint64_t geometry_version() const { return geometry_version_; }

  /// The triangles in a spatially coherent order: by the Morton code of their centroids as they
  /// were at the last set_mesh. Only a hint for speed (neighbours in this order lie close
  /// together, so a run of them has a small box); nothing's correctness depends on it, so it is
  /// not recomputed when vertices move, only with a new triangle list.
  std::span<const std::uint32_t> spatial_order() const { return spatial_order_; }
  /// Triangles per chunk of spatial_order(): chunk c holds spatial_order()[c * kChunk ...].
  static constexpr std::size_t kChunk = 16;
  /// The distinct vertices of chunk c's triangles (about a quarter of their 48 corners), so that a
  /// chunk's box costs a few loads: chunk_vertices()[chunk_vertex_start()[c] ..
  /// chunk_vertex_start()[c + 1]). Rebuilt with the triangle list, like spatial_order().
  std::span<const std::uint32_t> chunk_vertex_start() const { return chunk_vertex_start_; }
  std::span<const std::uint32_t> chunk_vertices() const { return chunk_vertices_; }

  /// A still surface's triangle corners in spatial order: corner c of triangle spatial_order()[k]
  /// at [3 k + c]; empty while the surface moves. Gathered when it comes to rest (set_mesh
  /// without motion, or set_positions with unchanged positions), so that a pass over the
  /// triangles in spatial order reads them in sequence where the vertex arrays are read at
  /// random: cache misses in a simulation step, whose fluid passes evict the surface between two
  /// detections. (A moving surface would gather them every step, for all of its triangles, where
  /// a detection reads the few near the blood.)
  std::span<const Vec3f> still_corners() const { return corners_; }
  /// A still surface's chunk boxes (the bounds of chunk c's corners); empty while it moves.
  std::span<const Aabb> still_chunk_boxes() const { return chunk_boxes_; }

  /// Triangles with repeated vertices or zero area at both ends of the step; detectors skip them.
  std::size_t degenerate_count() const { return degenerate_count_; }
  bool degenerate(std::size_t t) const { return degenerate_[t] != 0; }

  /// Two-way coupling: impulses (N s) that blood contacts applied to the vertices in the last
  /// response, barycentric-weighted. The host may feed them to its soft-body model.
  std::span<const Vec3f> vertex_impulses() const { return impulses_; }
  std::span<Vec3f> vertex_impulses() { return impulses_; }
  void clear_impulses();

  /// OpenMP threads for set_mesh / set_positions' per-triangle passes (0: the default, see
  /// hemo/parallel.hpp); a Simulation gives its tissue the fluid's setting.
  void set_threads(int threads) { threads_ = threads; }

 private:
  /// Degenerate flags from the flatness of each triangle in both shapes. `previous_flat`: the
  /// previous shape's flags are flat_ (the shape set_positions moved out of current_), else
  /// they are computed too; `same`: the current shape equals the one flat_ was computed for.
  void classify(bool previous_flat, bool same);
  void sort_spatially();
  /// At rest: corners_ and chunk_boxes_ from the current positions (still_corners()); else none.
  void set_corners(bool at_rest);
  std::vector<Vec3f> current_, previous_;
  std::vector<Triangle> triangles_;
  std::vector<std::uint8_t> degenerate_;
  std::vector<std::uint8_t> flat_;  // per triangle: zero area in the current shape
  std::vector<std::uint8_t> flat_previous_;  // classify's: the same for the previous shape
  std::vector<std::uint32_t> spatial_order_, spatial_rank_;  // rank: triangle t's place in the order
  std::vector<std::uint32_t> chunk_vertex_start_, chunk_vertices_;
  std::vector<Vec3f> corners_;
  std::vector<Aabb> chunk_boxes_;
  std::size_t degenerate_count_ = 0;
  std::vector<Vec3f> impulses_;
  std::uint64_t topology_version_ = 0;
  std::uint64_t geometry_version_ = 0;
  bool still_ = true;
  int threads_ = 0;
};

}  // namespace hemo
