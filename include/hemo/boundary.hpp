#pragma once
/// Tissue as an SPH boundary (Akinci et al. 2012): samples at fixed barycentric coordinates on
/// the triangles of a TissueSurface, moved with its vertices every step, with volumes
/// V_b = 1 / sum_k W(x_b - x_k) over the neighbouring samples. A triangle's samples are the
/// centroids of its n-fold subdivision (about one per spacing^2, at most two spacings apart along
/// its longest edge), or, on a sliver, where that would pack ~n^2 samples across a thin strip,
/// columns at most a spacing apart across its longest edge, as many samples in each as its height
/// needs. Both are chosen from the triangle's shape when the surface is (re)sampled.
///
/// On a deforming surface the volumes are not summed again every step: a sample's last exact
/// volume is carried over, scaled by its triangle's area ratio (the samples' areal density, which
/// V_b follows to first order: V_b ~ spacing^2), while its triangle has stretched by at most
/// kVolumeStrainTolerance along every edge and turned by at most kVolumeTurnTolerance, for at
/// most kVolumeRefreshShapes shapes (what it cannot see, the neighbouring surface bending towards
/// it, is bounded by the age); otherwise it is summed again.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "hemo/grid.hpp"
#include "hemo/kernels.hpp"
#include "hemo/parallel.hpp"
#include "hemo/status.hpp"
#include "hemo/surface.hpp"

namespace hemo {

/// How the samples enter the fluid's density and pressure (both solvers, FluidSettings::
/// boundary_model): sample b stands for a volume s V_b (its Akinci volume, summed with W_b, times
/// a strength s) with a kernel W_b, so a particle's density gains rho0 sum_b s V_b W_b(x_i - x_b), and the
/// pressure term (the particle's own pressure against the wall, Akinci et al. 2012) uses
/// grad W_b: the force stays the gradient of the density constraint, so the solvers and the
/// dynamics share one energy.
/// - akinci: W_b = the fluid's kernel, s = 1, samples a spacing apart. One layer of samples holds
///   the first fluid layer ~0.8 spacings off the wall and pushes it, per unit of its pressure,
///   ~0.65x as hard as the missing fluid would: that layer carries ~1.5x the hydrostatic pressure
///   (tank at rest: floor layer +54%, bottom pressure +13%).
/// - short: W_b of half the support, samples 0.4 spacings apart (at half a spacing our sampler's
///   pattern left the wall's density 12% lumpy along a flat floor, at 0.4 0.6%), and s such that
///   a particle one radius r from a flat wall gets the density of the fluid half-space the wall
///   replaces (boundary_strength). The first layer then rests at about r, and the steeper kernel
///   pushes it about as hard as the missing fluid's pressure would (measured on tanks at rest:
///   bottom pressure +0.2..0.6% at 14x14x28 spacings, +1.9..2.6% at 10x10x20, against +8.5% and
///   +13% for akinci, whose floor layer reads +54%).
///   It has ~5.5x the samples, each listed for a quarter of the area: the real-time step costs
///   ~1.4x on a still liver and ~2.3x on a squashed one (binning and volume sums).
/// Friction (the viscous term against the samples' velocity) and adhesion take the same s V_b and
/// support: with the short model they act within h / 2 (bind lists only those samples), and the
/// adhesion coefficients of the validation cases are tuned for akinci.
/// Boundary kernel support of the short model for a fluid support h.
inline float boundary_kernel_support(float fluid_support) { return 0.5f * fluid_support; }
/// The strength s of the short model: the density of the half-space beyond a plane at `distance`
/// from a particle (fluid kernel) over that of a flat continuous sheet of samples with Akinci
/// volumes (sheet kernel W_b, volumes summed with it too), by quadrature.
float boundary_strength(const CubicSplineKernel& fluid, const CubicSplineKernel& sheet, float distance);

struct BoundaryStats {
  std::size_t samples = 0;  ///< all samples on the surface
  std::size_t binned = 0;   ///< samples near the fluid's grid this step
  std::size_t active = 0;   ///< samples within the support of some particle
  std::size_t volumes_computed = 0;  ///< volumes summed exactly this step (0 for a static surface)
  std::size_t volumes_scaled = 0;    ///< volumes taken from an earlier exact one by the area ratio
  /// Volumes of steady samples kept exactly: nothing within h of them moved since they were summed.
  std::size_t volumes_kept = 0;
  std::size_t binnings_reused = 0;   ///< binds that kept the steady part's binning (see bind)
  double ms = 0.0;
};

/// For a solver that evaluates the boundary pairs at positions moved over the step (PBF: its
/// projections at the predicted positions): fluid particle s (sorted index) lists the samples
/// within h + extra[s] of its position shifted by (shift[3 s], shift[3 s + 1], shift[3 s + 2]),
/// a sphere that holds every point within h of its path over the step (centred on the path's
/// middle), with |shift_s| + extra[s] <= max. `max` is a constant per solver: the padded frame
/// grows by it (a steady part binned at another max is binned again).
struct BoundaryReach {
  const float* shift = nullptr;  ///< 3 per sorted particle (m); nullptr: the lists reach h
  const float* extra = nullptr;  ///< per sorted particle (m)
  float max = 0.0f;              ///< bound on every |shift_s| + extra[s] (m)
};

class BoundarySamples {
 public:
  /// Relative change of any edge length of a triangle beyond which its samples' volumes are summed again.
  static constexpr float kVolumeStrainTolerance = 0.005f;
  /// Cosine of the turn of a triangle's normal beyond which likewise (1 degree).
  static constexpr float kVolumeTurnTolerance = 0.99985f;
  /// Shapes (moving steps) after which a volume is summed again whatever its area did.
  static constexpr std::uint64_t kVolumeRefreshShapes = 8;
  /// Most samples a surface may get (~100 bytes each): beyond, place() places none and bind()
  /// fails with a message (a particle radius of microns on an organ asked for ~1e9).
  static constexpr std::size_t kMaxSamples = 20'000'000;

  /// Resamples if the surface's topology or the spacing changed, and sets the shape the samples
  /// take: the surface's current vertices (or its previous ones: at_previous); velocities = the
  /// surface's motion (current - previous) / dt, zero for dt <= 0. Positions are computed by bind,
  /// for the triangles near the fluid only; `surface` must stay alive and unchanged until then.
  void place(const TissueSurface& surface, float spacing, float dt, bool at_previous = false);
  /// Velocities of the bound samples that have fluid neighbours (the others are not read) from
  /// the surface's motion over a step of length dt (positions stay where bind put them). For a
  /// host that sets the step's end positions after the neighbour search.
  void set_velocities(const TissueSurface& surface, float dt);

  /// Whether the last velocities set were all zero (a still surface: set_velocities' fast path).
  bool still() const { return still_; }

  /// Off: every volume is summed exactly whenever the shape changed (default on, see above).
  void set_carry_volumes(bool on) { carry_volumes_ = on; }

  /// Bins the samples in the frame of `grid` (built over the fluid), lists for every fluid
  /// particle the samples closer than `radius` (in grid order, deterministic), and computes the
  /// volumes of the samples that have fluid neighbours.
  /// The samples are binned in two parts. The steady part: every sample in the padded frame of
  /// the triangles that did not move since the last bind (a still organ, the tray under a
  /// squashed one), kept as it is by the next binds while the grid's frame (origin, dims, cell
  /// size: see GridSettings::lattice_origin) stays the same and none of its triangles moves. The
  /// moving part: the samples of the other triangles within 2h of a particle (the grid's coarse
  /// occupancy), binned every bind. A steady sample's exact volume is kept while its steady set
  /// is the same and no moving sample is or was within h of it (volumes_kept); the carry of the
  /// class comment applies to the others.
  /// `reach` (BoundaryReach): the lists widened per particle.
  Status bind(const UniformGrid& grid, const CubicSplineKernel& kernel, int threads, BoundaryStats& stats,
              BoundaryReach reach = {});

  std::size_t sample_count() const { return tri_.size(); }
  /// Per fluid particle (sorted index) s: boundary neighbours indices()[offsets()[s] .. offsets()[s+1]),
  /// indices into the binned arrays below.
  std::span<const std::uint32_t> offsets() const { return offsets_; }
  std::span<const std::uint32_t> indices() const { return indices_; }
  /// Binned samples: positions, velocities (m, m/s), volumes (m^3).
  const float* x() const { return bx_.data(); }
  const float* y() const { return by_.data(); }
  const float* z() const { return bz_.data(); }
  const float* vx() const { return bvx_.data(); }
  const float* vy() const { return bvy_.data(); }
  const float* vz() const { return bvz_.data(); }
  const float* volume() const { return bvol_.data(); }
  /// x, y, z, volume of binned sample b at [4 b, 4 b + 4), for the samples some particle lists
  /// (the others are not set).
  const float* records() const { return records_.data(); }
  std::size_t binned_count() const { return bsrc_.size(); }
  /// Of which the steady part (the first ones).
  std::size_t steady_count() const { return steady_.end; }
  /// Triangle and barycentric weights of binned sample b (for impulses on the tissue vertices).
  std::uint32_t triangle_of(std::uint32_t b) const { return tri_[bsrc_[b]]; }
  Vec3f weights_of(std::uint32_t b) const { return bary_[bsrc_[b]]; }

 private:
  void resample(const TissueSurface& surface, float spacing);
  std::uint64_t topology_ = ~std::uint64_t{0};
  float spacing_ = 0.0f;
  std::string error_;  // set by resample when the surface needs more than kMaxSamples
  std::uint64_t fresh_key_ = ~std::uint64_t{0} - 1;
  // All samples, in sampling order.
  std::vector<std::uint32_t> tri_;
  std::vector<Vec3f> bary_;
  std::vector<std::uint32_t> first_;  // samples of triangle t: [first_[t], first_[t + 1])
  std::vector<Vec3f> pos_;              // placed in bind, for triangles near the fluid only
  std::vector<float> records_;          // records(): 4 floats per binned sample
  const TissueSurface* surface_ = nullptr;
  bool at_previous_ = false;
  float dt_ = 0.0f;
  std::vector<float> cached_volume_;        // per sample: the last exact volume,
  std::vector<std::uint64_t> volume_stamp_; // the geometry key it was summed at,
  std::vector<std::uint64_t> volume_shape_; // the shape serial it was summed at,
  std::vector<Vec3f> volume_edges_;         // and its triangle's squared edge lengths,
  std::vector<Vec3f> volume_normal_;        // normal (length: twice the area) then
  std::uint64_t shape_serial_ = 0;          // +1 whenever the placed shape changes
  bool carry_volumes_ = true;
  bool still_ = false;
  std::uint64_t last_geometry_ = ~std::uint64_t{0};
  // The grid frame a binning was made for.
  struct BinFrame {
    Vec3f origin{Vec3f::Zero()};
    Vec3i dims{Vec3i::Zero()};
    float cell = 0.0f;
    int pad = 0;
    bool operator==(const BinFrame&) const = default;
  };
  // One part of the binned samples: binned indices [begin, end), found by padded cell within
  // the box of cells [lo, lo + ext) that holds them, as dense prefix sums over that box (the
  // start of its cell c at start[c + 1]) or sorted keys (c, for a large box of few samples).
  struct Bins {
    std::uint32_t begin = 0, end = 0;
    Vec3i lo{Vec3i::Zero()}, ext{Vec3i::Zero()};
    bool dense = true;
    std::vector<std::uint32_t> start;
    std::vector<std::uint64_t> keys;
  };
  /// Samples of triangles `tris` (ascending) with a key in bins' box (scratch_keys_), sorted by
  /// cell (stable: sampling order within a cell) into bsrc_ from bins.begin on, their positions
  /// (pos_) into bx_, by_, bz_.
  void sort_bins(Bins& bins, const std::vector<std::uint32_t>& tris, std::size_t fluid, int threads);
  /// The volumes of the last bind's active samples back to zero (the invariant of volume()).
  void clear_last_volumes();
  /// Binned indices of padded cells (i0..i1, j, k) in `bins`.
  void row(const Bins& bins, int i0, int i1, int j, int k, std::uint32_t& s, std::uint32_t& e) const;
  // Per vertex: where the samples' shape had it at the last bind, and whether it moved since.
  // Per triangle: whether it is where it was then (steady), and whether its samples are in the
  // steady set.
  std::vector<Vec3f> last_vertices_;
  std::vector<std::uint8_t> vertex_moved_;
  bool have_last_vertices_ = false;
  std::vector<std::uint8_t> steady_tri_, in_steady_, near_tri_;
  std::size_t moving_set_samples_ = 0;  // samples of the triangles outside the steady set
  std::uint64_t last_bind_geometry_ = ~std::uint64_t{0};  // geometry_ at the last bind
  std::size_t newly_carried_ = 0;  // samples of steady triangles outside it, summed over the binds
  std::vector<std::uint32_t> part_tris_;
  Bins steady_, moving_;
  BinFrame steady_frame_;
  bool steady_valid_ = false;
  std::uint64_t bind_serial_ = 0;
  std::uint64_t steady_epoch_ = 0;  // +1 whenever the steady set changes
  std::vector<std::uint64_t> volume_epoch_;  // per sample: the steady epoch its volume was summed in,
  std::vector<std::uint8_t> volume_saw_moving_;  // and whether a moving sample was within h then
  std::vector<float> last_volume_;           // per sample: its volume at the bind
  std::vector<std::uint64_t> last_volume_bind_;  // of this serial
  // Binned samples of this step: the steady part, then the moving part.
  std::vector<std::uint32_t> bsrc_;
  std::vector<float> bx_, by_, bz_, bvx_, bvy_, bvz_, bvol_;
  // Which binned samples some particle lists: a bit per sample, an array per thread of the lists'
  // pass (no thread writes another's), `used_stride_` bytes apart, ORed by the compaction.
  std::vector<std::uint8_t> used_bits_;
  std::size_t used_stride_ = 0;
  int used_threads_ = 0;
  std::vector<std::uint32_t> active_;  // binned samples with fluid neighbours
  // A still surface binned the same way as at the last bind: the last bind's active samples,
  // whose volumes and records still hold, and the samples active now that were not then.
  std::vector<std::uint32_t> last_active_, fresh_b_, fresh_src_;
  std::size_t last_binned_ = 0;
  std::vector<std::uint32_t> compact_; // bind's scratch for active_
  std::vector<std::size_t> compact_count_;  // and where each thread's share of it starts there
  bool velocities_zero_ = false;       // every entry of bvx_, bvy_, bvz_ is zero
  // The same (their samples and binned indices), in sampling order unless the surface is still.
  std::vector<std::uint32_t> active_samples_, active_by_sample_, sort_keys_, sort_payload_;
  Vec3i pad_dims_{Vec3i::Zero()};
  int pad_ = 0;
  int threads_ = 0;  // the last bind's thread request, for set_velocities
  std::vector<CacheAligned<std::vector<std::uint32_t>>> local_lists_;  // per thread, during bind
  // Per thread of the lists' pass: the first fluid particle of its contiguous share and how many
  // entries its buffer holds (its particles' lists back to back, in particle order).
  std::vector<std::size_t> share_first_, share_entries_;
  std::vector<std::uint64_t> scratch_keys_;  // per sample: its key in its part's box, or none
  std::vector<std::pair<std::uint64_t, std::uint32_t>> sparse_scratch_;
  std::vector<std::uint32_t> part_end_;  // dense binning: samples in each thread's cells (prefix)
  std::vector<std::uint32_t> offsets_, indices_;
  std::uint64_t geometry_ = 0;
};

}  // namespace hemo
