#include "hemo/boundary.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <sstream>

#include "../collision/simd.hpp"
#include "../core/radix_sort.hpp"
#include "hemo/parallel.hpp"

namespace hemo {
namespace {

/// Most samples along a triangle's edge (or a column's height). A triangle that needs more is not
/// sampled more thinly: resample refuses the surface (before any sample is placed) naming it.
/// Until the twenty-eighth session this bound was 256 and silently thinned the samples of longer
/// triangles: the dam break's 30 cm floor, two triangles, got samples 1.17 mm apart along it
/// whatever the spacing, and from 44 particles per column width up (short model: spacing 0.42
/// mm, kernel support 1.04 mm) the floor let the fluid in; 740 floor particles were compressed
/// by 10-130% and PBF shot them off at up to 39 m/s.
constexpr int kMaxSamplesPerEdge = 1 << 16;
/// ceil(x) as a count in 1..kMaxSamplesPerEdge, bounded before the conversion: 1e20 m over a
/// millimetre is beyond an int, and a triangle of 1e30 m coordinates has an area of inf - inf.
/// Sets *capped where x is beyond the bound (or infinite).
int samples_along(float x, bool* capped = nullptr) {
  if (!(x > 1.0f)) return 1;  // also NaN
  if (!(x <= static_cast<float>(kMaxSamplesPerEdge))) {
    if (capped) *capped = true;
    return kMaxSamplesPerEdge;
  }
  return static_cast<int>(std::ceil(x));
}
constexpr std::uint64_t kNoKey = ~std::uint64_t{0};
constexpr float kFloatMax = std::numeric_limits<float>::max();
// The binned position arrays end in this many samples far from everything, so that the
// neighbour scan reads whole blocks of eight.
constexpr std::size_t kScanPad = 8;

/// How a triangle is sampled. Most triangles: the centroids of its n-fold subdivision, n^2
/// samples, about one per spacing^2 of area and at most 2 spacings apart along the longest edge.
/// A sliver (a long edge over a small area, e.g. the fan of a cut's cap) would get n^2 samples
/// from its length alone, ~100 on a 6 cm sliver a millimetre wide where its area needs a few:
/// it is sampled in columns across its longest edge instead, at most a spacing apart, each column
/// split into as many samples as its height needs (one where the sliver is thinner than a
/// spacing), which is about area / spacing^2 + length / spacing samples.
class TriangleSampling {
 public:
  TriangleSampling(const Vec3f& a, const Vec3f& b, const Vec3f& c, float spacing) : v_{a, b, c} {
    const float area = 0.5f * (b - a).cross(c - a).norm();
    float longest = 0.0f;
    for (int k = 0; k < 3; ++k)
      if (const float e = (v_[(k + 1) % 3] - v_[k]).norm(); e > longest) longest = e, k_ = k;
    const float want = std::max(std::sqrt(area) / spacing, 0.5f * longest / spacing);
    n_ = samples_along(want, &capped_);
    // The columns' frame: the longest edge from B = v_[k_] to C = v_[k_ + 1] (length L), A opposite
    // it, its foot at a along BC (inside [0, L]: BC is the longest edge).
    const Vec3f& B = v_[k_];
    const Vec3f e = v_[(k_ + 1) % 3] - B;
    length_ = longest;
    foot_ = longest > 0.0f ? std::clamp((v_[(k_ + 2) % 3] - B).dot(e) / longest, 0.0f, longest) : 0.0f;
    height_ = longest > 0.0f ? 2.0f * area / longest : 0.0f;
    spacing_ = spacing;
    columns_ = samples_along(longest / spacing, &capped_);
    std::size_t in_columns = 0;
    if (!capped_)  // (a capped triangle is refused; its columns need not be counted)
      for (int i = 0; i < columns_; ++i) in_columns += column_samples(column_x(i));
    use_columns_ = 4 * in_columns <= static_cast<std::size_t>(n_) * n_;
    count_ = use_columns_ ? in_columns : static_cast<std::size_t>(n_) * n_;
  }
  std::size_t count() const { return count_; }
  /// Whether the triangle needs more than kMaxSamplesPerEdge samples along an edge or a column.
  bool capped() const { return capped_; }

  /// f(w) for every sample: w its weights of the corners (a, b, c).
  template <class F>
  void for_each(F&& f) const {
    if (!use_columns_) {
      const float inv = 1.0f / (3.0f * n_);
      for (int j = 0; j < n_; ++j)
        for (int i = 0; i + j < n_; ++i) {
          // Centroids of the upward and downward sub-triangles of lattice cell (i, j).
          const float u = (3 * i + 1) * inv, v = (3 * j + 1) * inv;
          f(Vec3f(1.0f - u - v, u, v));
          if (i + j + 1 < n_) {
            const float u2 = (3 * i + 2) * inv, v2 = (3 * j + 2) * inv;
            f(Vec3f(1.0f - u2 - v2, u2, v2));
          }
        }
      return;
    }
    for (int i = 0; i < columns_; ++i) {
      const float x = column_x(i);
      const float t = thickness(x);  // the triangle's height over x, as a fraction of A's
      const int q = column_samples(x);
      for (int j = 0; j < q; ++j) {
        // alpha: A's weight (the height as a fraction of A's); then x = alpha a + gamma L.
        const float alpha = t * (j + 0.5f) / q;
        const float gamma = std::max((x - alpha * foot_) / length_, 0.0f);
        const float beta = std::max(1.0f - alpha - gamma, 0.0f);
        Vec3f w;
        w[k_] = beta, w[(k_ + 1) % 3] = gamma, w[(k_ + 2) % 3] = alpha;
        f(w);
      }
    }
  }

 private:
  /// The height of the triangle over x along BC, as a fraction of A's height: rising from B to A's
  /// foot, falling from there to C.
  float thickness(float x) const {
    if (x <= foot_) return foot_ > 0.0f ? x / foot_ : 1.0f;
    return length_ > foot_ ? (length_ - x) / (length_ - foot_) : 1.0f;
  }
  /// Column i's place along BC, and how many samples its height there needs.
  float column_x(int i) const { return (i + 0.5f) * length_ / columns_; }
  /// (A column's height is at most the longest edge, whose count was not capped.)
  int column_samples(float x) const { return samples_along(thickness(x) * height_ / spacing_); }
  Vec3f v_[3];
  int k_ = 0;  // the longest edge: v_[k_] -> v_[k_ + 1]
  int n_ = 1, columns_ = 1;
  float length_ = 0.0f, foot_ = 0.0f, height_ = 0.0f, spacing_ = 0.0f;
  bool use_columns_ = false, capped_ = false;
  std::size_t count_ = 0;
};
}  // namespace

float boundary_strength(const CubicSplineKernel& fluid, const CubicSplineKernel& sheet, float distance) {
  // Simpson's rule on [a, b] of f.
  auto integrate = [](double a, double b, auto&& f) {
    constexpr int kIntervals = 2000;  // even
    if (b <= a) return 0.0;
    const double step = (b - a) / kIntervals;
    double sum = f(a) + f(b);
    for (int k = 1; k < kIntervals; ++k) sum += (k % 2 ? 4.0 : 2.0) * f(a + k * step);
    return sum * step / 3.0;
  };
  const double z = distance, h = fluid.support(), hb = sheet.support();
  // Half-space beyond the plane: shells of radius u > z cut by it, cap area 2 pi u (u - z).
  const double missing = integrate(z, h, [&](double u) { return fluid.value(float(u)) * 2.0 * std::numbers::pi * u * (u - z); });
  // Sheet with areal sample density n: density n int W_b dA at height z, volume 1 / (n int W_b dA)
  // (the samples' volumes are summed with their own kernel); the plane integrals in polar form,
  // u^2 = rho^2 + z^2 (the 2 pi cancels).
  const double sheet_density = integrate(z, hb, [&](double u) { return sheet.value(float(u)) * u; }) /
                               integrate(0.0, hb, [&](double u) { return sheet.value(float(u)) * u; });
  return sheet_density > 0.0 ? static_cast<float>(missing / sheet_density) : 0.0f;
}

void BoundarySamples::resample(const TissueSurface& surface, float spacing) {
  tri_.clear();
  bary_.clear();
  first_.assign(surface.triangle_count() + 1, 0);
  const auto verts = surface.vertices();
  const auto tris = surface.triangles();
  // Counted before anything is placed: a spacing far below the triangles' size asks for billions.
  double total = 0.0;
  std::size_t capped = 0, first_capped = 0;
  double capped_edge = 0.0;  // the first capped triangle's longest edge (in double: a 1e20 m edge
                             // has a float squared length of infinity)
  for (std::size_t t = 0; t < tris.size(); ++t) {
    if (surface.degenerate(t)) continue;
    const Vec3f &a = verts[tris[t][0]], &b = verts[tris[t][1]], &c = verts[tris[t][2]];
    const TriangleSampling ts(a, b, c, spacing);
    total += static_cast<double>(ts.count());
    if (ts.capped() && capped++ == 0) {
      first_capped = t;
      capped_edge = std::max({(b - a).cast<double>().norm(), (c - b).cast<double>().norm(), (a - c).cast<double>().norm()});
    }
  }
  error_.clear();
  if (capped > 0) {
    std::ostringstream m;
    m << "boundary samples: " << capped << " triangle(s) need more than " << kMaxSamplesPerEdge
      << " samples along an edge at a sample spacing of " << spacing << " m (triangle " << first_capped
      << ": longest edge " << capped_edge << " m); split them, or use a larger particle radius or boundary_spacing";
    error_ = m.str();
  } else if (total > static_cast<double>(kMaxSamples)) {
    std::ostringstream m;
    m << "boundary samples: " << tris.size() << " triangles at a sample spacing of " << spacing << " m need "
      << total << " samples; at most " << kMaxSamples << " (a larger particle radius or boundary_spacing)";
    error_ = m.str();
  }
  for (std::size_t t = 0; t < tris.size() && error_.empty(); ++t) {  // (an error: first_ stays all zero)
    first_[t] = static_cast<std::uint32_t>(tri_.size());
    if (surface.degenerate(t)) continue;
    TriangleSampling(verts[tris[t][0]], verts[tris[t][1]], verts[tris[t][2]], spacing).for_each([&](const Vec3f& w) {
      tri_.push_back(static_cast<std::uint32_t>(t));
      bary_.push_back(w);
    });
  }
  first_[tris.size()] = static_cast<std::uint32_t>(tri_.size());
  pos_.assign(tri_.size(), Vec3f::Zero());
  have_last_vertices_ = false;
  in_steady_.assign(tris.size(), 0);
  moving_set_samples_ = tri_.size();
  steady_tri_.assign(tris.size(), 0);
  steady_valid_ = false;
  last_volume_.assign(tri_.size(), 0.0f);
  last_volume_bind_.assign(tri_.size(), kNoKey);
  volume_epoch_.assign(tri_.size(), kNoKey);
  volume_saw_moving_.assign(tri_.size(), 1);
  cached_volume_.assign(tri_.size(), 0.0f);
  volume_stamp_.assign(tri_.size(), kNoKey);
  volume_shape_.assign(tri_.size(), kNoKey);
  volume_edges_.assign(tri_.size(), Vec3f::Zero());
  volume_normal_.assign(tri_.size(), Vec3f::Zero());
  topology_ = surface.topology_version();
  spacing_ = spacing;
}

void BoundarySamples::place(const TissueSurface& surface, float spacing, float dt, bool at_previous) {
  if (surface.topology_version() != topology_ || spacing != spacing_) resample(surface, spacing);
  // Volumes are cached per shape. The previous shape has no version of its own: unless it equals
  // the current one (a still tissue), it gets a key that never repeats, so nothing is reused.
  const bool still = surface.still();
  geometry_ = (!at_previous || still) ? surface.geometry_version() : fresh_key_--;
  if (geometry_ != last_geometry_) {
    ++shape_serial_;
    last_geometry_ = geometry_;
  }
  // Positions are computed in bind, only for triangles near the fluid.
  surface_ = &surface;
  at_previous_ = at_previous;
  dt_ = dt;
}

void BoundarySamples::set_velocities(const TissueSurface& surface, float dt) {
  const auto cur = surface.vertices();
  const auto prev = surface.previous_vertices();
  const auto tris = surface.triangles();
  const float inv_dt = dt > 0.0f ? 1.0f / dt : 0.0f;
  const std::int64_t na = static_cast<std::int64_t>(active_.size());
  still_ = surface.still();
  if (still_) {
    // A still surface's velocities are zero, for every binned sample: set once when it comes to
    // rest, then kept (bind's resizes add zeros). Writing the active samples' zeros every call
    // cost a store miss each (~14,500 per call on the still liver, twice a step).
    if (!velocities_zero_) {
      std::fill(bvx_.begin(), bvx_.end(), 0.0f);
      std::fill(bvy_.begin(), bvy_.end(), 0.0f);
      std::fill(bvz_.begin(), bvz_.end(), 0.0f);
      velocities_zero_ = true;
    }
    return;
  }
  velocities_zero_ = false;
#pragma omp parallel num_threads(threads_for(threads_, static_cast<std::size_t>(na) / 2))
  {
    // In sampling order a triangle's samples come together: its corners' displacements are taken
    // once for all of them.
    std::uint32_t of = ~std::uint32_t{0};
    Vec3f d0 = Vec3f::Zero(), d1 = Vec3f::Zero(), d2 = Vec3f::Zero();
#pragma omp for schedule(static)
    for (std::int64_t a = 0; a < na; ++a) {
      const std::uint32_t b = active_by_sample_[a];
      const std::uint32_t k = active_samples_[a];
      if (tri_[k] != of) {
        of = tri_[k];
        const Triangle& f = tris[of];
        d0 = cur[f[0]] - prev[f[0]], d1 = cur[f[1]] - prev[f[1]], d2 = cur[f[2]] - prev[f[2]];
      }
      const Vec3f& w = bary_[k];
      const Vec3f v = inv_dt * (w[0] * d0 + w[1] * d1 + w[2] * d2);
      bvx_[b] = v.x();
      bvy_[b] = v.y();
      bvz_[b] = v.z();
    }
  }
}

// Called for every row of cells around every fluid cell and every summed sample: inlined.
[[gnu::always_inline]] inline void BoundarySamples::row(const Bins& bins, int i0, int i1, int j, int k,
                                                        std::uint32_t& s, std::uint32_t& e) const {
  i0 = std::max(i0, bins.lo.x()) - bins.lo.x();
  i1 = std::min(i1, bins.lo.x() + bins.ext.x() - 1) - bins.lo.x();
  j -= bins.lo.y();
  k -= bins.lo.z();
  if (bins.begin == bins.end || i0 > i1 || j < 0 || k < 0 || j >= bins.ext.y() || k >= bins.ext.z()) {
    s = e = 0;
    return;
  }
  const std::uint64_t base = static_cast<std::uint64_t>(bins.ext.x()) *
                             (static_cast<std::uint64_t>(j) + static_cast<std::uint64_t>(bins.ext.y()) * k);
  if (bins.dense) {
    s = bins.start[base + i0 + 1];  // the start of cell c is at [c + 1]
    e = bins.start[base + i1 + 2];
  } else {
    const auto lo = std::lower_bound(bins.keys.begin(), bins.keys.end(), base + i0);
    const auto hi = std::lower_bound(lo, bins.keys.end(), base + i1 + 1);
    s = bins.begin + static_cast<std::uint32_t>(lo - bins.keys.begin());
    e = bins.begin + static_cast<std::uint32_t>(hi - bins.keys.begin());
  }
}

void BoundarySamples::sort_bins(Bins& bins, const std::vector<std::uint32_t>& tris, std::size_t fluid, int threads) {
  // The keys (scratch_keys_) are in the part's box (bins.lo, bins.ext), set by the caller.
  std::size_t n = 0;  // samples of the triangles (an upper bound of those kept)
  for (std::uint32_t t : tris) n += first_[t + 1] - first_[t];
  const std::uint64_t cells =
      static_cast<std::uint64_t>(bins.ext.x()) * bins.ext.y() * static_cast<std::uint64_t>(bins.ext.z());
  bins.dense = cells <= std::max<std::uint64_t>(std::uint64_t{1} << 22, 8 * (n + fluid));
  bins.keys.clear();
  const std::uint32_t offset = bins.begin;
  if (bins.dense) {
    // Counting sort without a cursor copy of the (large, mostly empty) cell array: counts at
    // [c + 1], inclusive prefix sums (the end of cell c), then a backward scatter that leaves
    // the start of cell c at [c + 1] and keeps the sampling order within a cell.
    // Each thread owns a contiguous range of cells (its part of the array: no sharing); every
    // thread reads all keys, but counts, sums and scatters only its own.
    std::vector<std::uint32_t>& start = bins.start;
    start.resize(cells + 2);
    const int NT = (n > 20000 || cells > (std::uint64_t{1} << 18)) ? threads : 1;
    part_end_.assign(NT + 1, 0);
#pragma omp parallel num_threads(NT)
    {
      const int t = omp_get_thread_num();
      const std::uint64_t c0 = cells * t / NT, c1 = cells * (t + 1) / NT;  // cells [c0, c1)
      std::fill(start.begin() + c0 + 1, start.begin() + c1 + 1, 0u);
      for (std::uint32_t tri : tris)
        for (std::uint32_t k = first_[tri]; k < first_[tri + 1]; ++k) {
          const std::uint64_t key = scratch_keys_[k];
          if (key >= c0 && key < c1) ++start[key + 1];  // kNoKey is never below c1
        }
      for (std::uint64_t c = c0 + 1; c < c1; ++c) start[c + 1] += start[c];
      part_end_[t + 1] = c1 > c0 ? start[c1] : 0;  // this part's count
#pragma omp barrier
#pragma omp single
      {
        for (int u = 0; u < NT; ++u) part_end_[u + 1] += part_end_[u];
        start[0] = offset;
        start[cells + 1] = offset + part_end_[NT];
        bsrc_.resize(offset + part_end_[NT]);
        bx_.resize(bsrc_.size()), by_.resize(bsrc_.size()), bz_.resize(bsrc_.size());
      }
      const std::uint32_t shift = offset + part_end_[t];
      if (shift != 0)
        for (std::uint64_t c = c0; c < c1; ++c) start[c + 1] += shift;
      for (auto it = tris.rbegin(); it != tris.rend(); ++it)
        for (std::uint32_t k = first_[*it + 1]; k-- > first_[*it];) {
          const std::uint64_t key = scratch_keys_[k];
          if (key >= c0 && key < c1) {  // the position goes along: read in sampling order here
            const std::uint32_t b = --start[key + 1];
            bsrc_[b] = k;
            bx_[b] = pos_[k].x(), by_[b] = pos_[k].y(), bz_[b] = pos_[k].z();
          }
        }
    }
  } else {
    sparse_scratch_.clear();
    for (std::uint32_t tri : tris)
      for (std::uint32_t k = first_[tri]; k < first_[tri + 1]; ++k)
        if (scratch_keys_[k] != kNoKey) sparse_scratch_.emplace_back(scratch_keys_[k], k);
    std::sort(sparse_scratch_.begin(), sparse_scratch_.end());  // (key, sample): stable by sample
    bsrc_.resize(offset + sparse_scratch_.size());
    bx_.resize(bsrc_.size()), by_.resize(bsrc_.size()), bz_.resize(bsrc_.size());
    bins.keys.resize(sparse_scratch_.size());
    for (std::size_t q = 0; q < sparse_scratch_.size(); ++q) {
      bins.keys[q] = sparse_scratch_[q].first;
      const std::uint32_t k = sparse_scratch_[q].second;
      bsrc_[offset + q] = k;
      bx_[offset + q] = pos_[k].x(), by_[offset + q] = pos_[k].y(), bz_[offset + q] = pos_[k].z();
    }
  }
  bins.end = static_cast<std::uint32_t>(bsrc_.size());
}

void BoundarySamples::clear_last_volumes() {
  for (const std::uint32_t b : last_active_) bvol_[b] = 0.0f;
  last_active_.clear();
}

Status BoundarySamples::bind(const UniformGrid& grid, const CubicSplineKernel& kernel, int threads_req,
                             BoundaryStats& stats, BoundaryReach extra) {
  if (!error_.empty()) return Status::error(error_);
  const double t0 = omp_get_wtime();
  const std::size_t nf = grid.particle_count();
  offsets_.assign(nf + 1, 0);
  // Volumes are zero but for the active samples (those some particle lists): the last bind's
  // are cleared below (before the binned arrays' resize) instead of all binned samples' every
  // bind (a serial fill of ~0.5 MB), unless the binning and the shape are the same.
  last_active_.swap(active_);
  active_.clear();
  stats.samples = tri_.size();
  ++bind_serial_;
  if (nf == 0 || tri_.empty()) {
    clear_last_volumes();
    indices_.clear();
    bsrc_.clear();
    steady_ = moving_ = {};
    steady_valid_ = false;
    have_last_vertices_ = false;
    stats.ms += 1e3 * (omp_get_wtime() - t0);
    return {};
  }
  threads_ = threads_req;
  const int threads = threads_for(threads_req, nf);
  const float h = kernel.support(), h2 = h * h;
  const int reach = std::max(1, static_cast<int>(std::ceil(h / grid.cell_size() - 1e-4f)));
  // Lists reach up to h + extra.max; a listed sample's volume needs its neighbours within h.
  const bool widened = extra.shift != nullptr && extra.extra != nullptr && extra.max > 0.0f;
  const float max_extra = widened ? extra.max : 0.0f;
  const int list_reach_max = std::max(reach, static_cast<int>(std::ceil((h + max_extra) / grid.cell_size() - 1e-4f)));
  pad_ = reach + list_reach_max;
  const Vec3i dims = grid.dims();
  pad_dims_ = dims + Vec3i::Constant(2 * pad_);
  const Vec3f origin = grid.origin();
  const float inv = grid.inverse_cell_size();

  if (!surface_) {
    clear_last_volumes();
    indices_.clear();
    return Status::error("boundary samples: bind before place");
  }
  const auto verts = at_previous_ ? surface_->previous_vertices() : surface_->vertices();
  const auto tris = surface_->triangles();
  const auto prev = surface_->previous_vertices();
  const auto cur = surface_->vertices();
  const std::int64_t nt = static_cast<std::int64_t>(tris.size());

  // Which triangles are where they were at the last bind (the first bind: those that did not
  // move over the surface's last step), and whether the steady part still holds: same frame,
  // none of its triangles moved.
  const BinFrame frame{origin, dims, grid.cell_size(), pad_};
  bool set_holds = steady_valid_;  // no triangle of the steady set moved
  std::size_t newly_steady = 0;    // samples of steady triangles outside the steady set
  const bool same_shape = have_last_vertices_ && geometry_ == last_bind_geometry_;
  if (same_shape) {  // the same shape: nothing moved
    std::fill(steady_tri_.begin(), steady_tri_.end(), std::uint8_t{1});
    newly_steady = moving_set_samples_;
  } else {
    // Which vertices moved since the last bind (the first bind: over the surface's last step).
    const std::int64_t nv = static_cast<std::int64_t>(verts.size());
    last_vertices_.resize(nv);
    vertex_moved_.resize(nv);
    const bool have_last = have_last_vertices_;
#pragma omp parallel for num_threads(threads) schedule(static) if (nv > 8000)
    for (std::int64_t v = 0; v < nv; ++v) {
      vertex_moved_[v] = have_last ? last_vertices_[v] != verts[v] : prev[v] != cur[v];
      last_vertices_[v] = verts[v];
    }
#pragma omp parallel for num_threads(threads) schedule(static) reduction(&& : set_holds) \
    reduction(+ : newly_steady) if (nt > 8000)
    for (std::int64_t t = 0; t < nt; ++t) {
      const Triangle& f = tris[t];
      const bool same = !(vertex_moved_[f[0]] | vertex_moved_[f[1]] | vertex_moved_[f[2]]);
      steady_tri_[t] = same;
      if (in_steady_[t] && !same) set_holds = false;
      if (!in_steady_[t] && same) newly_steady += first_[t + 1] - first_[t];
    }
  }
  last_bind_geometry_ = geometry_;
  have_last_vertices_ = true;
  // Samples that came to rest outside the set are binned every bind until the set is made again
  // (which bins all of its samples once): made again when the samples binned so (summed over the
  // binds) reach its size, so that neither costs more than twice what the best choice would have.
  if (set_holds) {
    newly_carried_ += newly_steady;
    if (newly_carried_ > std::max<std::size_t>(2048, steady_.end - steady_.begin)) set_holds = false;
  }
  // A new set is a new epoch (the samples' neighbourhoods may have changed, see the volumes);
  // the same set binned in another frame is not.
  if (!set_holds) {
    newly_carried_ = 0;
    ++steady_epoch_;
  }
  const bool steady_holds = set_holds && frame == steady_frame_;
  stats.binnings_reused += steady_holds && steady_.end > steady_.begin;

  const Vec3f box_lo = origin - Vec3f::Constant(pad_ * grid.cell_size());
  const Vec3f box_hi = origin + (dims + Vec3i::Constant(pad_)).cast<float>() * grid.cell_size();
  // Padded cell coordinate of x along axis ax: UniformGrid::cell_of's arithmetic, shifted by the
  // padding (as a float: it may lie outside the padded frame).
  auto padded_cell = [&](float x, int ax) { return std::floor((x - origin[ax]) * inv) + static_cast<float>(pad_); };
  scratch_keys_.resize(tri_.size());
  // Positions and keys of triangle t's samples in the box of `bins` (kNoKey outside the padded
  // frame; the box holds every sample of the part's triangles inside the frame).
  auto key_samples = [&](std::int64_t t, const Bins& bins) {
    const Vec3f& a = verts[tris[t][0]];
    const Vec3f& b = verts[tris[t][1]];
    const Vec3f& c = verts[tris[t][2]];
    for (std::uint32_t k = first_[t]; k < first_[t + 1]; ++k) {
      const Vec3f& w = bary_[k];
      const Vec3f p = w[0] * a + w[1] * b + w[2] * c;
      pos_[k] = p;
      std::uint64_t key = 0, stride = 1;
      for (int ax = 0; ax < 3; ++ax) {
        const float q = padded_cell(p[ax], ax);
        if (!(q >= 0.0f && q < static_cast<float>(pad_dims_[ax]))) {
          key = kNoKey;
          break;
        }
        key += stride * static_cast<std::uint64_t>(static_cast<int>(q) - bins.lo[ax]);
        stride *= static_cast<std::uint64_t>(bins.ext[ax]);
      }
      scratch_keys_[k] = key;
    }
  };
  // Bounds of triangle t's vertices.
  auto tri_box = [&](std::int64_t t, Vec3f& lo, Vec3f& hi) {
    const Vec3f& a = verts[tris[t][0]];
    const Vec3f& b = verts[tris[t][1]];
    const Vec3f& c = verts[tris[t][2]];
    lo = a.cwiseMin(b).cwiseMin(c), hi = a.cwiseMax(b).cwiseMax(c);
  };
  auto misses_frame = [&](std::int64_t t) {
    Vec3f lo, hi;
    tri_box(t, lo, hi);
    return (hi.array() < box_lo.array()).any() || (lo.array() > box_hi.array()).any();
  };

  if (!steady_holds) {
    // The steady part: every sample in the padded frame of the steady set's triangles, so that
    // it serves every fluid within this frame. A new set: the triangles steady now; the same set
    // in a new frame: the same triangles.
    part_tris_.clear();
    moving_set_samples_ = 0;
    for (std::int64_t t = 0; t < nt; ++t) {
      // 1: in the steady part; 2: steady too, but no samples in the frame (when it moves, the
      // part is made again like for any of its triangles); 0: moving.
      const bool member = set_holds ? in_steady_[t] != 0 : steady_tri_[t] != 0;
      in_steady_[t] = member ? 2 : 0;
      if (!member) moving_set_samples_ += first_[t + 1] - first_[t];
      if (!member || first_[t] == first_[t + 1] || misses_frame(t)) continue;
      in_steady_[t] = 1;
      part_tris_.push_back(static_cast<std::uint32_t>(t));
    }
    const std::int64_t np = static_cast<std::int64_t>(part_tris_.size());
    steady_.lo = Vec3i::Zero();  // the whole padded frame: the part serves any fluid in it
    steady_.ext = pad_dims_;
#pragma omp parallel for num_threads(threads) schedule(dynamic, 64) if (np > 2000)
    for (std::int64_t q = 0; q < np; ++q) key_samples(part_tris_[q], steady_);
    bsrc_.clear();
    steady_.begin = 0;
    sort_bins(steady_, part_tris_, nf, threads);
    steady_frame_ = frame;
    steady_valid_ = true;
  }

  // The moving part: the samples of the other triangles within 2h of a particle (a sample's
  // volume needs its own neighbours within h), found by the grid's coarse occupancy: first for
  // the surface's spatial chunks, then for the triangles of the chunks that pass.
  part_tris_.clear();
  // The moving part's triangles' vertex bounds.
  float vlo[3] = {kFloatMax, kFloatMax, kFloatMax}, vhi[3] = {-kFloatMax, -kFloatMax, -kFloatMax};
  if (moving_set_samples_ > 0) {
    const auto order = surface_->spatial_order();
    const auto chunk_start = surface_->chunk_vertex_start();
    const auto chunk_verts = surface_->chunk_vertices();
    constexpr std::int64_t kChunk = TissueSurface::kChunk;
    const std::int64_t chunks = (nt + kChunk - 1) / kChunk;
    const Vec3f grow = Vec3f::Constant((2.0f * h + max_extra) * (1.0f + 1e-3f));
    near_tri_.assign(nt, 0);
#pragma omp parallel for num_threads(threads) schedule(dynamic, 16) if (nt > 4000) \
    reduction(min : vlo[:3]) reduction(max : vhi[:3])
    for (std::int64_t ch = 0; ch < chunks; ++ch) {
      Aabb box;
      for (std::uint32_t q = chunk_start[ch]; q < chunk_start[ch + 1]; ++q) box.extend(verts[chunk_verts[q]]);
      Vec3i ca, cb;
      if (!grid.box_may_hold_particles(box.lo - grow, box.hi + grow, ca, cb)) continue;
      for (std::int64_t k = ch * kChunk; k < std::min(nt, (ch + 1) * kChunk); ++k) {
        const std::uint32_t t = order[k];
        if (in_steady_[t] || first_[t] == first_[t + 1]) continue;
        Vec3f lo, hi;
        tri_box(t, lo, hi);
        if (!grid.box_may_hold_particles(lo - grow, hi + grow, ca, cb)) continue;
        near_tri_[t] = 1;
        for (int ax = 0; ax < 3; ++ax) vlo[ax] = std::min(vlo[ax], lo[ax]), vhi[ax] = std::max(vhi[ax], hi[ax]);
      }
    }
    for (std::int64_t t = 0; t < nt; ++t)
      if (near_tri_[t]) part_tris_.push_back(static_cast<std::uint32_t>(t));
  }
  {
    // The moving part's box: the cells of its triangles' boxes, one more on every side for the
    // samples' rounding, within the padded frame (the cell of a bound is the bound of the
    // vertices' cells: padded_cell is monotonic).
    Vec3i lo = pad_dims_, hi = Vec3i::Constant(-1);
    if (!part_tris_.empty())
      for (int ax = 0; ax < 3; ++ax) {
        const float top = static_cast<float>(pad_dims_[ax]);
        lo[ax] = static_cast<int>(std::clamp(padded_cell(vlo[ax], ax), -1.0f, top)) - 1;
        hi[ax] = static_cast<int>(std::clamp(padded_cell(vhi[ax], ax), -1.0f, top)) + 1;
      }
    lo = lo.cwiseMax(Vec3i::Zero()), hi = hi.cwiseMin(pad_dims_ - Vec3i::Ones());
    moving_.lo = lo;
    moving_.ext = (hi - lo + Vec3i::Ones()).cwiseMax(Vec3i::Zero());  // empty: hi < lo
    const std::int64_t np = static_cast<std::int64_t>(part_tris_.size());
#pragma omp parallel for num_threads(threads) schedule(dynamic, 64) if (np > 2000)
    for (std::int64_t q = 0; q < np; ++q) key_samples(part_tris_[q], moving_);
  }
  bsrc_.resize(steady_.end);
  moving_.begin = steady_.end;
  sort_bins(moving_, part_tris_, nf, threads);
  const std::size_t nb = bsrc_.size();
  // A still surface in the same shape and binning as at the last bind, with no moving part: the
  // last bind's volumes and records of the samples active then and now still hold (a sample's
  // volume depends on the shape alone), and only the samples that change state are written.
  const bool incremental =
      surface_->still() && same_shape && steady_holds && moving_.begin == moving_.end && nb == last_binned_;
  if (!incremental) {
    clear_last_volumes();
  }
  bx_.resize(nb + kScanPad), by_.resize(nb + kScanPad), bz_.resize(nb + kScanPad);
  std::fill(bx_.begin() + nb, bx_.end(), 1e30f);  // squared distances overflow to inf: never near
  std::fill(by_.begin() + nb, by_.end(), 1e30f);
  std::fill(bz_.begin() + nb, bz_.end(), 1e30f);
  bvx_.resize(nb), bvy_.resize(nb), bvz_.resize(nb);
  bvol_.resize(nb, 0.0f);
  stats.binned = nb;
  last_binned_ = nb;  // (a bind that returns below binned none: the next one is not incremental)
  if (nb == 0) {
    indices_.clear();
    stats.ms += 1e3 * (omp_get_wtime() - t0);
    return {};
  }

  // Fluid -> boundary lists in one pass over the occupied fluid cells: every thread appends the
  // lists of its particles to its own buffer (a particle's list: rows of cells in order, samples
  // in binned order, so the result does not depend on the thread count), then they are gathered
  // in particle order.
  const float *fx = grid.sorted_x(), *fy = grid.sorted_y(), *fz = grid.sorted_z();
  const auto occupied = grid.occupied_cells();
  const std::int64_t nc = static_cast<std::int64_t>(occupied.size());
  // A bit per binned sample and thread, zeroed every bind (2 x 15 KB for the pour's ~120,000);
  // 8 bytes of slack for the last block's two-byte store.
  used_threads_ = threads;
  used_stride_ = (nb + 7) / 8 + 8;
  used_bits_.assign(static_cast<std::size_t>(threads) * used_stride_, 0);
  local_lists_.resize(threads);
  share_first_.assign(threads, nf);
  share_entries_.assign(threads, 0);
  const Bins* parts[2];  // the parts that hold samples
  int nparts = 0;
  for (const Bins* bins : {&steady_, &moving_})
    if (bins->begin < bins->end) parts[nparts++] = bins;
#pragma omp parallel num_threads(threads)
  {
    const int tid = omp_get_thread_num();
    // The buffer keeps its size across binds (only `n` entries are this bind's): appending is
    // branch-free (append_lanes; a loop over the near lanes' bits mispredicted on their
    // unpredictable counts).
    std::vector<std::uint32_t>& out = local_lists_[tid];
    std::size_t n = 0, first = nf;  // entries written; the share's first particle
    std::vector<std::pair<std::uint32_t, std::uint32_t>> ranges;
    // The near lanes of each block of the cell's ranges over all its particles: a sample is
    // flagged used once per cell, not once per particle that lists it (~8 per cell; the flags'
    // scattered byte stores were a quarter of this pass).
    std::vector<std::uint8_t> cell_near;
    // (Hoisted: the lanes' vector stores and the flags' stores may alias the vectors' members,
    // which the loops would otherwise load again at every block.)
    const float *sbx = bx_.data(), *sby = by_.data(), *sbz = bz_.data();
    std::uint8_t* used = used_bits_.data() + static_cast<std::size_t>(tid) * used_stride_;
    // Contiguous shares of the cells: each thread's lists and flags stay in its own cache (bench
    // realtime, two and three alternating runs: boundary 0.383-0.395 ms per step on the still
    // liver against 0.427-0.437 with chunks of 64 cells handed out dynamically, 1.80-1.83 against
    // 1.86-1.87 on the squashed one; shares of equal particle counts instead: 0.423-0.430).
#pragma omp for schedule(static) nowait
    for (std::int64_t ci = 0; ci < nc; ++ci) {
      const OccupiedCell& cell = occupied[ci];
      if (first == nf) first = cell.particles.begin;
      const Vec3i c = cell.coords + Vec3i::Constant(pad_);
      ranges.clear();
      std::size_t lanes = 0;  // lanes a particle of this cell writes at most
      // The cells that the lists of this cell's particles may reach: its neighbours within reach,
      // or (widened) those that the particles' spheres overlap.
      Vec3i ca = c - Vec3i::Constant(reach), cb = c + Vec3i::Constant(reach);
      if (widened) {
        Vec3f lo = Vec3f::Constant(kFloatMax), hi = Vec3f::Constant(-kFloatMax);
        for (std::uint32_t p = cell.particles.begin; p < cell.particles.end; ++p) {
          const Vec3f q(fx[p] + extra.shift[3 * p], fy[p] + extra.shift[3 * p + 1], fz[p] + extra.shift[3 * p + 2]);
          const float rad = h + extra.extra[p];
          lo = lo.cwiseMin(q - Vec3f::Constant(rad)), hi = hi.cwiseMax(q + Vec3f::Constant(rad));
        }
        for (int ax = 0; ax < 3; ++ax) {
          // In padded cells, within the frame's padding (|shift| + extra <= max).
          const float a = std::floor((lo[ax] - origin[ax]) * inv) + static_cast<float>(pad_);
          const float b = std::floor((hi[ax] - origin[ax]) * inv) + static_cast<float>(pad_);
          // (fmax / fmin: a NaN from a caller's non-finite sphere takes the whole reach.)
          ca[ax] = std::max(c[ax] - list_reach_max, static_cast<int>(std::fmax(a, -1.0f)));
          cb[ax] = std::min(c[ax] + list_reach_max, static_cast<int>(std::fmin(b, static_cast<float>(pad_dims_[ax]))));
        }
      }
      for (int k = ca.z(); k <= cb.z(); ++k)
        for (int j = ca.y(); j <= cb.y(); ++j) {
          for (int part = 0; part < nparts; ++part) {
            std::uint32_t rs = 0, re = 0;
            row(*parts[part], ca.x(), cb.x(), j, k, rs, re);
            if (rs < re) ranges.emplace_back(rs, re), lanes += (re - rs + 7) & ~7u;
          }
        }
      cell_near.assign(lanes / 8, 0);
      for (std::uint32_t p = cell.particles.begin; p < cell.particles.end; ++p) {
        const std::size_t start = n;
        if (out.size() < n + lanes) out.resize(std::max(2 * out.size(), n + lanes));
        std::uint32_t* o = out.data();
        using namespace detail::simd;
        float rp = h, qx = fx[p], qy = fy[p], qz = fz[p];  // the list's sphere
        if (widened) {
          rp += extra.extra[p];
          qx += extra.shift[3 * p], qy += extra.shift[3 * p + 1], qz += extra.shift[3 * p + 2];
        }
        const f8 px = splat(qx), py = splat(qy), pz = splat(qz), hh = splat(rp * rp);
        std::uint8_t* cn = cell_near.data();
        for (const auto& [rs, re] : ranges)
          for (std::uint32_t b = rs; b < re; b += 8, ++cn) {  // eight samples at a time, in binned order
            const f8 dx = px - load(sbx + b), dy = py - load(sby + b), dz = pz - load(sbz + b);
            unsigned near = mask(dx * dx + dy * dy + dz * dz < hh);
            if (re - b < 8) near &= (1u << (re - b)) - 1u;  // lanes past the range belong to other cells
            n = static_cast<std::size_t>(append_lanes(o + n, b, near) - o);
            *cn |= static_cast<std::uint8_t>(near);
          }
        offsets_[p + 1] = static_cast<std::uint32_t>(n - start);
      }
      // The cell's near lanes into this thread's bits: a block's eight at once, branch-free (a
      // byte store per near lane, a loop over its bits, mispredicted on their counts and took
      // as many samples as the lanes' distances: perf of the still pour, 2026-12-25).
      const std::uint8_t* cn = cell_near.data();
      for (const auto& [rs, re] : ranges)
        for (std::uint32_t b = rs; b < re; b += 8, ++cn) {
          std::uint16_t w;
          std::memcpy(&w, used + (b >> 3), sizeof w);
          w = static_cast<std::uint16_t>(w | (static_cast<unsigned>(*cn) << (b & 7u)));
          std::memcpy(used + (b >> 3), &w, sizeof w);
        }
    }
    share_first_[tid] = first;
    share_entries_[tid] = n;
  }
  for (std::size_t p = 0; p < nf; ++p) offsets_[p + 1] += offsets_[p];
  indices_.resize(offsets_[nf]);  // every entry written below (a resize without a clear fills only growth)
  // Each thread's buffer in one copy (a copy per particle, of ~11 entries, cost a call and its
  // size branches each time).
#pragma omp parallel for num_threads(threads) schedule(static, 1)
  for (int t = 0; t < threads; ++t)
    if (share_entries_[t] > 0)
      std::memcpy(indices_.data() + offsets_[share_first_[t]], local_lists_[t].data(),
                  share_entries_[t] * sizeof(std::uint32_t));

  // The samples some fluid particle reads, in binned order: sixteen flags at a time, their set
  // lanes appended branch-free, into a buffer that keeps its size (a resize of active_ to nb
  // zero-filled ~0.4 MB every bind). Each thread compacts a contiguous share of the flags (whole
  // groups of sixteen) to its share's place in the buffer (it yields at most one entry per flag),
  // then the shares are joined in order: the same list for any thread count. On one thread this
  // serial part cost ~0.1 ms of the still liver's ~0.8 ms bind while the other thread waited.
  if (compact_.size() < nb + 16) compact_.resize(nb + 16);
  const int ct = threads_for(threads_req, nb / 16);
  compact_count_.assign(static_cast<std::size_t>(ct) + 1, 0);
  const std::size_t groups = nb / 16;
#pragma omp parallel num_threads(ct)
  {
    const int t = omp_get_thread_num();
    const std::uint32_t b0 = static_cast<std::uint32_t>(16 * (groups * t / ct));
    const std::uint32_t b1 = t + 1 == ct ? static_cast<std::uint32_t>(nb) : static_cast<std::uint32_t>(16 * (groups * (t + 1) / ct));
    std::uint32_t* const first = compact_.data() + b0;
    std::uint32_t* out = first;
    std::uint32_t b = b0;
    for (; b + 16 <= b1; b += 16) {
      unsigned m = 0;  // the sixteen samples' bits, over every thread's array
      for (int u = 0; u < used_threads_; ++u) {
        std::uint16_t w;
        std::memcpy(&w, used_bits_.data() + static_cast<std::size_t>(u) * used_stride_ + (b >> 3), sizeof w);
        m |= w;
      }
      out = detail::simd::append_lanes(out, b, m & 0xffu);
      out = detail::simd::append_lanes(out, b + 8, m >> 8);
    }
    for (; b < b1; ++b) {
      unsigned bit = 0;
      for (int u = 0; u < used_threads_; ++u)
        bit |= (used_bits_[static_cast<std::size_t>(u) * used_stride_ + (b >> 3)] >> (b & 7u)) & 1u;
      *out = b;
      out += bit;
    }
    compact_count_[t + 1] = static_cast<std::size_t>(out - first);
#pragma omp barrier
#pragma omp single
    {
      for (int u = 0; u < ct; ++u) compact_count_[u + 1] += compact_count_[u];
      active_.resize(compact_count_[ct]);  // every entry written below
      active_samples_.resize(compact_count_[ct]);
      active_by_sample_.resize(compact_count_[ct]);
    }
    // The same samples in sampling order (by triangle), for the passes that read their
    // triangles and per-sample state (set_velocities, the volumes): in binned (cell) order each
    // of those reads was a cache miss of its own. A still surface's velocities are zero and its
    // volumes cached: there the sort below costs more than it saves (still liver: boundary
    // +0.05-0.1 ms).
    for (std::size_t q = 0, a = compact_count_[t]; a < compact_count_[t + 1]; ++q, ++a) {
      const std::uint32_t sb = first[q];
      active_[a] = sb;
      active_samples_[a] = bsrc_[sb];
      active_by_sample_[a] = sb;
    }
  }
  if (!surface_->still())
    detail::radix_sort(active_samples_, active_by_sample_, sort_keys_, sort_payload_,
                       detail::bits_for(tri_.empty() ? 0 : tri_.size() - 1));
  set_velocities(*surface_, dt_);

  // Akinci volumes of the samples that have fluid neighbours: cached while the shape is unchanged;
  // kept for a steady sample while nothing within h of it moved since it was summed (its steady
  // set is the same, and no moving sample was within h then or is now: it sees the same
  // neighbours at the same places); scaled by the area ratio while the triangle has changed little
  // (see the header); else summed.
  std::size_t computed = 0, scaled = 0, kept = 0;
  // Which samples get a volume and a record: every active one, or (incremental) those active now
  // and not at the last bind, the last bind's that are no longer active losing their volume.
  const std::uint32_t* sel_b = active_by_sample_.data();
  const std::uint32_t* sel_src = active_samples_.data();
  std::int64_t nai = static_cast<std::int64_t>(active_.size());
  if (incremental) {
    fresh_b_.clear();
    fresh_src_.clear();
    std::size_t i = 0, j = 0;  // both ascending in binned order (a still surface's are not re-sorted)
    const std::size_t nl = last_active_.size(), nn = active_.size();
    while (i < nl || j < nn) {
      if (j == nn || (i < nl && last_active_[i] < active_[j])) {
        bvol_[last_active_[i++]] = 0.0f;
      } else if (i == nl || active_[j] < last_active_[i]) {
        fresh_b_.push_back(active_[j]);
        fresh_src_.push_back(bsrc_[active_[j]]);
        ++j;
      } else {
        ++i, ++j;
      }
    }
    sel_b = fresh_b_.data();
    sel_src = fresh_src_.data();
    nai = static_cast<std::int64_t>(fresh_b_.size());
  }
  last_active_.clear();
  const float inv_h = kernel.inverse_support();
  const detail::simd::f8 h2v = detail::simd::splat(h2);
  const detail::simd::i8 lane_index{0, 1, 2, 3, 4, 5, 6, 7};
  // W of the samples of `bins` within h of binned sample b (cell c) into acc; whether there was any.
  auto sum_part = [&](const Bins& bins, std::uint32_t b, const Vec3i& c, detail::simd::f8& acc, bool weigh) {
    using namespace detail::simd;
    const f8 px = splat(bx_[b]), py = splat(by_[b]), pz = splat(bz_[b]);
    unsigned any = 0;
    for (int k = c.z() - reach; k <= c.z() + reach; ++k)
      for (int j = c.y() - reach; j <= c.y() + reach; ++j) {
        std::uint32_t s = 0, e = 0;
        row(bins, c.x() - reach, c.x() + reach, j, k, s, e);
        for (std::uint32_t q = s; q < e; q += 8) {
          const f8 dx = px - load(bx_.data() + q), dy = py - load(by_.data() + q), dz = pz - load(bz_.data() + q);
          const f8 r2 = dx * dx + dy * dy + dz * dz;
          const auto in = (r2 < h2v) & (lane_index + static_cast<std::int32_t>(q) < static_cast<std::int32_t>(e));
          any |= mask(in);
          if (!weigh) continue;
          const f8 qq = vsqrt(r2) * inv_h;
          const f8 w = qq <= 0.5f ? kernel.inner(qq) : kernel.outer(qq);
          acc += in ? w : f8{};
        }
      }
    return any != 0;
  };
  const bool still = surface_->still();
#pragma omp parallel num_threads(threads) reduction(+ : computed, scaled, kept)
  {
    // A triangle's samples come one after the other: its edges and normal are taken once.
    std::uint32_t shape_of = ~std::uint32_t{0};
    Vec3f edges = Vec3f::Zero(), normal = Vec3f::Zero();
    float area2 = 0.0f;  // |normal|
#pragma omp for schedule(dynamic, 256)
    for (std::int64_t a = 0; a < nai; ++a) {
      const std::uint32_t b = sel_b[a];
      const std::uint32_t src = sel_src[a];
      if (volume_stamp_[src] == geometry_) {
        bvol_[b] = cached_volume_[src];
        // The carry below is for the binds of a moving surface: a still one does not keep its
        // samples' last volumes (two scattered stores each). When it starts to move, a triangle
        // that did not move gets the same volume from the kept or the scaled branch (its cached
        // one, times an area ratio of exactly 1).
        if (!still) last_volume_[src] = bvol_[b], last_volume_bind_[src] = bind_serial_;
        continue;
      }
      // A triangle where it was at the last bind gets the volume the carry below gave it then
      // (same edges, same normal, same ratio), while the carry's age allows.
      if (carry_volumes_ && steady_tri_[tri_[src]] && last_volume_bind_[src] == bind_serial_ - 1 &&
          shape_serial_ - volume_shape_[src] < kVolumeRefreshShapes) {
        ++scaled;
        bvol_[b] = last_volume_[src];
        last_volume_bind_[src] = bind_serial_;
        continue;
      }
      // The sample's padded cell, for the neighbour sums below.
      auto cell = [&] {
        Vec3i c;
        for (int ax = 0; ax < 3; ++ax) c[ax] = static_cast<int>(padded_cell(ax == 0 ? bx_[b] : ax == 1 ? by_[b] : bz_[b], ax));
        return c;
      };
      const bool steady = b < steady_.end;
      if (steady && volume_epoch_[src] == steady_epoch_ && !volume_saw_moving_[src]) {
        const Vec3i c = cell();
        detail::simd::f8 unused{};
        if (!sum_part(moving_, b, c, unused, false)) {
          ++kept;
          bvol_[b] = cached_volume_[src];
          last_volume_[src] = bvol_[b], last_volume_bind_[src] = bind_serial_;
          volume_stamp_[src] = geometry_;
          volume_shape_[src] = shape_serial_;
          continue;
        }
      }
      if (tri_[src] != shape_of) {
        shape_of = tri_[src];
        const Triangle& f = tris[shape_of];
        const Vec3f e0 = verts[f[1]] - verts[f[0]], e1 = verts[f[2]] - verts[f[1]], e2 = verts[f[0]] - verts[f[2]];
        edges = Vec3f(e0.squaredNorm(), e1.squaredNorm(), e2.squaredNorm());
        normal = e0.cross(-e2);  // length: twice the area
        area2 = normal.norm();
      }
      if (carry_volumes_ && volume_shape_[src] != kNoKey && shape_serial_ - volume_shape_[src] < kVolumeRefreshShapes) {
        const Vec3f& edges0 = volume_edges_[src];
        const Vec3f& normal0 = volume_normal_[src];
        const float a0 = normal0.norm();
        // Squared lengths within (1 +- tol)^2 ~ 1 +- 2 tol; the normals' angle within the turn.
        const bool small = ((edges - edges0).cwiseAbs().array() <= 2.0f * kVolumeStrainTolerance * edges0.array()).all() &&
                           normal.dot(normal0) >= kVolumeTurnTolerance * area2 * a0;
        if (small) {
          ++scaled;
          bvol_[b] = cached_volume_[src] * (area2 / a0);
          last_volume_[src] = bvol_[b], last_volume_bind_[src] = bind_serial_;
          continue;
        }
      }
      ++computed;
      // Eight neighbours at a time: W(r) lane-wise (CubicSplineKernel's pieces), over lanes within
      // h and inside the row; the steady part's, then the moving part's.
      detail::simd::f8 acc{};
      const Vec3i c = cell();
      (void)sum_part(steady_, b, c, acc, true);
      const bool saw_moving = sum_part(moving_, b, c, acc, true);
      volume_epoch_[src] = steady ? steady_epoch_ : kNoKey;
      volume_saw_moving_[src] = saw_moving;
      float sum = 0.0f;
      for (int k = 0; k < 8; ++k) sum += acc[k];
      bvol_[b] = 1.0f / sum;  // sum >= W(0) > 0: the sample is its own neighbour
      last_volume_[src] = bvol_[b], last_volume_bind_[src] = bind_serial_;
      cached_volume_[src] = bvol_[b];
      volume_stamp_[src] = geometry_;
      volume_shape_[src] = shape_serial_;
      volume_edges_[src] = edges;
      volume_normal_[src] = normal;
    }
  }
  // Position and volume of every sample some particle reads, as one record (the fluid's pair
  // sums read them eight at a time without gathers; the others are not read).
  records_.resize(4 * bsrc_.size());
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::int64_t a = 0; a < nai; ++a) {
    const std::uint32_t b = sel_b[a];
    float* r = records_.data() + 4 * static_cast<std::size_t>(b);
    r[0] = bx_[b], r[1] = by_[b], r[2] = bz_[b], r[3] = bvol_[b];
  }
  stats.active = active_.size();
  stats.volumes_computed = computed;
  stats.volumes_scaled = scaled;
  stats.volumes_kept = kept;
  stats.ms += 1e3 * (omp_get_wtime() - t0);
  return {};
}

}  // namespace hemo
