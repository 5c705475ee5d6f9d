#include <algorithm>
#include <atomic>
#include <string>

#include "hemo/parallel.hpp"
#include "hemo/surface.hpp"

namespace hemo {
namespace {
/// Versions are drawn from one counter for every surface of the process, so that a version names
/// one shape (or triangle list) of one surface: a cache keyed by it cannot mistake another
/// surface, or a surface made later at the same address, for the one it was made from.
std::uint64_t next_version() {
  static std::atomic<std::uint64_t> counter{0};
  return counter.fetch_add(1, std::memory_order_relaxed) + 1;
}
}  // namespace

Status validate_mesh(const SurfaceMesh& mesh) {
  if (mesh.vertices.size() >= std::numeric_limits<std::uint32_t>::max())
    return Status::error("mesh has too many vertices (" + std::to_string(mesh.vertices.size()) + ")");
  for (std::size_t v = 0; v < mesh.vertices.size(); ++v)
    if (!usable_position(mesh.vertices[v]))
      return Status::error("mesh vertex " + std::to_string(v) + " has a NaN, infinite or absurdly large coordinate");
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
    for (std::uint32_t i : mesh.triangles[t])
      if (i >= mesh.vertices.size())
        return Status::error("mesh triangle " + std::to_string(t) + " refers to vertex " +
                             std::to_string(i) + " but there are only " +
                             std::to_string(mesh.vertices.size()) + " vertices");
  return {};
}

Status TissueSurface::set_mesh(SurfaceMesh mesh, std::span<const Vec3f> previous) {
  if (Status s = validate_mesh(mesh); !s) return s;
  if (!previous.empty() && previous.size() != mesh.vertices.size())
    return Status::error("previous positions: " + std::to_string(previous.size()) +
                         " given for " + std::to_string(mesh.vertices.size()) + " vertices");
  for (std::size_t v = 0; v < previous.size(); ++v)
    if (!usable_position(previous[v]))
      return Status::error("previous position of vertex " + std::to_string(v) + " is NaN, infinite or absurdly large");
  current_ = std::move(mesh.vertices);
  triangles_ = std::move(mesh.triangles);
  if (previous.empty())
    previous_ = current_;
  else
    previous_.assign(previous.begin(), previous.end());
  impulses_.assign(current_.size(), Vec3f::Zero());
  still_ = previous.empty() || std::equal(previous_.begin(), previous_.end(), current_.begin());
  classify(false, false);
  sort_spatially();
  set_corners(still_);
  topology_version_ = next_version();
  geometry_version_ = next_version();
  return {};
}

Status TissueSurface::set_positions(std::span<const Vec3f> current) {
  if (current.size() != current_.size())
    return Status::error("set_positions: " + std::to_string(current.size()) + " positions for " +
                         std::to_string(current_.size()) + " vertices (use set_mesh after a cut)");
  for (std::size_t v = 0; v < current.size(); ++v)
    if (!usable_position(current[v]))
      return Status::error("set_positions: vertex " + std::to_string(v) + " is NaN, infinite or absurdly large");
  const bool same = std::equal(current.begin(), current.end(), current_.begin());
  // Still and given the same positions again (a host that hands over a resting organ's vertices
  // every step): nothing changes.
  if (same && still_) return {};
  if (!same) geometry_version_ = next_version();
  still_ = same;  // the previous shape is the one replaced
  previous_.swap(current_);
  current_.assign(current.begin(), current.end());
  classify(true, same);
  set_corners(same);  // same: it comes to rest (a still one returned above)
  return {};
}

void TissueSurface::set_corners(bool at_rest) {
  corners_.clear();
  chunk_boxes_.clear();
  if (!at_rest) return;
  // In triangle order, each triangle's corners stored at its place in the spatial order: the
  // loads stream and the stores scatter (a gather in spatial order waits on every triangle's
  // vertex loads: 2-3x slower, ~0.16 ms for the liver in its tray).
  const std::size_t m = triangles_.size();
  corners_.resize(3 * m);
  for (std::size_t t = 0; t < m; ++t) {
    const Triangle& f = triangles_[t];
    Vec3f* o = corners_.data() + 3 * static_cast<std::size_t>(spatial_rank_[t]);
    o[0] = current_[f[0]];
    o[1] = current_[f[1]];
    o[2] = current_[f[2]];
  }
  chunk_boxes_.assign((m + kChunk - 1) / kChunk, Aabb{});
  for (std::size_t q = 0; q < 3 * m; ++q) chunk_boxes_[q / (3 * kChunk)].extend(corners_[q]);
}

void TissueSurface::sort_spatially() {
  const std::size_t m = triangles_.size();
  Aabb box;
  for (const Vec3f& v : current_) box.extend(v);
  const Vec3f extent = (box.hi - box.lo).cwiseMax(Vec3f::Constant(1e-30f));
  // 10 bits per axis, interleaved: a 30-bit Morton code of the centroid in the mesh's box.
  auto spread = [](std::uint32_t v) {
    v &= 0x3ff;
    v = (v | (v << 16)) & 0x030000ff;
    v = (v | (v << 8)) & 0x0300f00f;
    v = (v | (v << 4)) & 0x030c30c3;
    v = (v | (v << 2)) & 0x09249249;
    return v;
  };
  std::vector<std::uint64_t> keys(m);
  for (std::size_t t = 0; t < m; ++t) {
    const Triangle& f = triangles_[t];
    const Vec3f c = (current_[f[0]] + current_[f[1]] + current_[f[2]]) / 3.0f;
    std::uint32_t q[3];
    for (int a = 0; a < 3; ++a)
      q[a] = static_cast<std::uint32_t>(std::clamp((c[a] - box.lo[a]) / extent[a], 0.0f, 1.0f) * 1023.0f);
    const std::uint64_t code = spread(q[0]) | (spread(q[1]) << 1) | (spread(q[2]) << 2);
    keys[t] = (code << 32) | t;  // ties keep the input order
  }
  std::sort(keys.begin(), keys.end());
  spatial_order_.resize(m);
  spatial_rank_.resize(m);
  for (std::size_t t = 0; t < m; ++t) {
    spatial_order_[t] = static_cast<std::uint32_t>(keys[t] & 0xffffffffu);
    spatial_rank_[spatial_order_[t]] = static_cast<std::uint32_t>(t);
  }
  const std::size_t chunks = (m + kChunk - 1) / kChunk;
  chunk_vertex_start_.assign(chunks + 1, 0);
  chunk_vertices_.clear();
  chunk_vertices_.reserve(m);  // about 0.6 distinct vertices per triangle on a closed organ
  for (std::size_t c = 0; c < chunks; ++c) {
    const std::size_t first = chunk_vertices_.size();
    for (std::size_t k = c * kChunk; k < std::min(m, (c + 1) * kChunk); ++k)
      for (std::uint32_t v : triangles_[spatial_order_[k]])
        if (std::find(chunk_vertices_.begin() + first, chunk_vertices_.end(), v) == chunk_vertices_.end())
          chunk_vertices_.push_back(v);
    chunk_vertex_start_[c + 1] = static_cast<std::uint32_t>(chunk_vertices_.size());
  }
}

void TissueSurface::clear_impulses() { std::fill(impulses_.begin(), impulses_.end(), Vec3f::Zero()); }

void TissueSurface::classify(bool previous_flat, bool same) {
  auto flat = [](const Vec3f& a, const Vec3f& b, const Vec3f& c) {
    // In float first: an area well above float rounding (|ab x ac| > 1e-6 of the squared longest
    // edge, where the rounding is below 4e-7 of it) is not flat; only the rest in double.
    const Vec3f fab = b - a, fac = c - a;
    const float fscale = std::max({fab.squaredNorm(), fac.squaredNorm(), (fac - fab).squaredNorm()});
    if (fab.cross(fac).squaredNorm() > 1e-12f * fscale * fscale) return false;
    const Vec3d ab = fab.cast<double>(), ac = fac.cast<double>();  // the same float edges, widened
    const double scale = std::max({ab.squaredNorm(), ac.squaredNorm(), (ac - ab).squaredNorm()});
    return !(ab.cross(ac).squaredNorm() > 1e-24 * scale * scale);
  };
  const std::int64_t m = static_cast<std::int64_t>(triangles_.size());
  flat_previous_.swap(flat_);  // previous_flat: the previous shape is the one flat_ describes
  flat_previous_.resize(m);
  flat_.resize(m);
  degenerate_.resize(m);
  std::size_t count = 0;
  // One pass per triangle, on the surface's threads: a moving organ pays it every step (the
  // 14,838 triangles of the liver in its tray: ~0.08 ms on one thread, 57% of set_positions).
  const int threads = threads_for(threads_, static_cast<std::size_t>(m) / 4);
#pragma omp parallel for num_threads(threads) schedule(static) reduction(+ : count) if (threads > 1)
  for (std::int64_t t = 0; t < m; ++t) {
    const Triangle& f = triangles_[t];
    if (!previous_flat) flat_previous_[t] = flat(previous_[f[0]], previous_[f[1]], previous_[f[2]]);
    flat_[t] = same ? flat_previous_[t] : flat(current_[f[0]], current_[f[1]], current_[f[2]]);
    const bool repeated = f[0] == f[1] || f[1] == f[2] || f[0] == f[2];
    degenerate_[t] = repeated || (flat_[t] && flat_previous_[t]);
    count += degenerate_[t];
  }
  degenerate_count_ = count;
}

}  // namespace hemo
