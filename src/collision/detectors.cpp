// The four detectors. Each runs the same cheap reject (detail::may_touch_*) and exact test
// (detail::exact_test) on its candidates, inside one shared driver (DetectorBase::run).
#include <omp.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstring>
#include <limits>

#include "../core/radix_sort.hpp"
#include "hemo/parallel.hpp"
#include "narrow_phase.hpp"

namespace hemo {
namespace {

using detail::CallContext;
using detail::PreparedTriangle;

/// Thread-local contact buffers, merged and sorted at the end.
struct Collector {
  std::vector<CacheAligned<std::vector<Contact>>> per_thread;
  std::vector<std::size_t> candidates, capped;
  void reset(int threads) {
    per_thread.resize(threads);
    for (auto& v : per_thread) v.clear();
    candidates.assign(threads, 0);
    capped.assign(threads, 0);
  }
  /// Per thread: its contacts' keys sorted (then an end mark) with their positions in its buffer.
  struct Sorted {
    std::vector<std::uint64_t> keys, keys2;
    std::vector<std::uint32_t> perm, perm2;
  };
  std::vector<CacheAligned<Sorted>> sorted;
  std::vector<std::uint32_t> slot, multi;  // counting sort: per particle its next output index; those with several contacts
  std::vector<std::size_t> head;  // merge position in each thread's sorted run
  /// The merged order: (thread << 32) | position in the thread's buffer.
  std::vector<std::uint64_t> source;
  /// Above every key: a particle index is below 2^32 - 2 (the grid takes fewer than 2^32 - 1
  /// particles), so (particle << bits) | triangle never reaches all ones.
  static constexpr std::uint64_t kEndOfRun = ~std::uint64_t{0};

  /// source[0, total) from the threads' sorted runs: two by a branch-free pick of the smaller head
  /// (which run supplies the next key is a coin toss for the branch predictor), more by a scan.
  /// Keys are distinct (a pair is found by one thread), so the order does not depend on the
  /// thread count.
  void merge_runs(std::size_t total) {
    const int T = static_cast<int>(sorted.size());
    if (T == 2) {
      const std::uint64_t *ka = sorted[0].keys.data(), *kb = sorted[1].keys.data();
      const std::uint32_t *pa = sorted[0].perm.data(), *pb = sorted[1].perm.data();
      std::size_t i = 0, j = 0;
      for (std::size_t o = 0; o < total; ++o) {
        const bool b = kb[j] < ka[i];
        source[o] = b ? (std::uint64_t{1} << 32) | pb[j] : pa[i];
        j += b;
        i += !b;
      }
      return;
    }
    head.assign(T, 0);
    for (std::size_t o = 0; o < total; ++o) {
      int best = 0;
      for (int t = 1; t < T; ++t)
        if (sorted[t].keys[head[t]] < sorted[best].keys[head[best]]) best = t;
      source[o] = (static_cast<std::uint64_t>(best) << 32) | sorted[best].perm[head[best]++];
    }
  }

  /// Where counting by particle beats the radix sort: at most two particle indices per contact
  /// and a count array within a core's cache. Its cost grows with the particle indices (zeroed,
  /// summed): at 100k particles it took 0.71-0.76 ms against the radix sort's 0.25 at 30,726
  /// triangles (15,432 contacts, 6.5 indices per contact) and 1.03-1.09 against 0.46-0.72 at
  /// 122,904 (29,754 contacts, 3.4 per contact). The paper's table has 1.1-1.9 per contact.
  static constexpr std::size_t kCountingPerContact = 2, kCountingMaxParticles = 1u << 16;

  /// `out` sorted by particle from a count of each particle's contacts (the particle indices are
  /// few beside the contacts: a pour's film, one to three contacts per particle), then each
  /// particle's few contacts by triangle (they come in the triangles' spatial order). One thread:
  /// the radix sort's first passes ran on the triangle bits, equal for a triangle's consecutive
  /// contacts, so each count waited on the last one's store (`bench collision`, three alternating
  /// runs: sort 0.024-0.029 -> 0.015-0.016 ms at 2,200 x 2,052, 0.049-0.066 -> 0.032-0.033 at
  /// 4,800 x 2,052, 0.081-0.107 -> 0.093-0.099 at 8,100 x 13,070). Both threads, each counting
  /// and placing its own buffer's contacts, were slower (0.136-0.195 ms at 8,100 x 13,070: the
  /// threads' stores share the output's cache lines).
  void counting_sort(std::vector<Contact>& out, std::size_t particles) {
    slot.assign(particles + 1, 0);
    for (const auto& v : per_thread)
      for (const Contact& c : v) ++slot[c.particle + 1];
    // slot[p] becomes the start of particle p's contacts; those with several are listed (a
    // branch-free append) for the sort by triangle below.
    multi.resize(particles);
    std::size_t nm = 0;
    for (std::size_t p = 0; p < particles; ++p) {
      multi[nm] = static_cast<std::uint32_t>(p);
      nm += slot[p + 1] > 1;
      slot[p + 1] += slot[p];
    }
    for (const auto& v : per_thread)
      for (const Contact& c : v) out[slot[c.particle]++] = c;
    // Now slot[p] is the end of particle p's contacts (the start of p + 1's).
    for (std::size_t q = 0; q < nm; ++q) {
      const std::uint32_t p = multi[q];
      const std::size_t b = p > 0 ? slot[p - 1] : 0, e = slot[p];
      for (std::size_t i = b + 1; i < e; ++i)
        for (std::size_t j = i; j > b && out[j - 1].triangle > out[j].triangle; --j) std::swap(out[j - 1], out[j]);
    }
  }

  /// Merges the thread buffers into `out`, sorted by particle then triangle. Every thread sorts
  /// its own contacts' (particle, triangle) keys by radix (in its own cache), the sorted runs are
  /// merged by key into an order of sources, and the 40-byte contacts are moved once, into place.
  /// It replaced threads sorting and merging the contacts themselves, and (where contacts were
  /// dense) one thread's counting sort over every particle index, which read the other thread's
  /// buffer across cores: at 1M and 100k particles x 30,726 triangles (~15,500 contacts) the
  /// merge went 0.34 -> 0.25 and 0.58-0.61 -> 0.25-0.27 ms (docs/MEASUREMENTS.md).
  void finish(std::vector<Contact>& out, DetectStats& st, std::size_t particles, std::size_t triangles) {
    const double t0 = omp_get_wtime();
    std::size_t total = 0;
    for (auto& v : per_thread) total += v.size();
    out.resize(total);
    if (total > 0 && particles <= kCountingPerContact * total && particles <= kCountingMaxParticles) {
      counting_sort(out, particles);
    } else if (total > 0) {
      // (particle, triangle) packed into as few bits as the counts need: fewer radix passes.
      const unsigned tri_bits = detail::bits_for(triangles > 0 ? triangles - 1 : 0);
      const unsigned key_bits = tri_bits + detail::bits_for(particles > 0 ? particles - 1 : 0);
      const int T = static_cast<int>(per_thread.size());
      sorted.resize(T);
      source.resize(total);
#pragma omp parallel num_threads(T) if (T > 1 && total > 4096)
      {
#pragma omp for schedule(static, 1)
        for (int t = 0; t < T; ++t) {
          const std::vector<Contact>& v = per_thread[t];
          Sorted& so = sorted[t];
          so.keys.resize(v.size());
          so.perm.resize(v.size());
          for (std::size_t k = 0; k < v.size(); ++k) {
            so.keys[k] = (std::uint64_t{v[k].particle} << tri_bits) | v[k].triangle;
            so.perm[k] = static_cast<std::uint32_t>(k);
          }
          detail::radix_sort(so.keys, so.perm, so.keys2, so.perm2, key_bits);
          so.keys.push_back(kEndOfRun);
        }
#pragma omp single
        merge_runs(total);
#pragma omp for schedule(static)
        for (std::int64_t i = 0; i < static_cast<std::int64_t>(total); ++i)
          out[i] = per_thread[source[i] >> 32][source[i] & 0xffffffffu];
      }
    }
    for (std::size_t c : candidates) st.candidates += c;
    for (std::size_t c : capped) st.capped += c;
    st.contacts = out.size();
    st.sort_ms += 1e3 * (omp_get_wtime() - t0);
  }
};

/// Tests particle runs against one triangle in two phases. scan(): the cheap reject on blocks of
/// eight lanes, branch-free, writing the surviving particles' indices and coordinates into small
/// buffers (left-packed, eight lanes at a time: gathering the survivors' six coordinates back by
/// index took 9% of a call's time at 8,100 x 13,070, and the packed copies made the call 1.5-2.5%
/// faster on one thread and on two, also at 1M x 30,726);
/// finish() (or a full buffer): the survivors loaded eight at a time, their outcome mostly
/// decided in the same lanes (classify_static8: contacts recorded at once, clear pairs dropped),
/// the rest by the exact test. Runs are short (a row of cells holds ~10 particles, a triangle's
/// runs ~25 of which ~3 survive): deciding per block whether anything survived, and what, cost
/// more in mispredicted branches than the arithmetic itself (measured on the 8,100 x 13,070
/// benchmark: 1.66 -> 1.37 ms on one thread). A tester that sees one run (standalone's cell-triangle
/// pairs, brute's all-particle run) or a box grown by a fast particle's reach (mostly empty blocks)
/// decides each block's survivors in place instead: there the batching only added work
/// (standalone 10-15%, brute 13%, the still liver's collision in bench realtime 2-6% slower).
class TriangleTester {
 public:
  /// prep: the triangle's data with its planes computed. buffered: batch the survivors of all
  /// runs (false: decide each block's survivors in place).
  TriangleTester(const TissueSurface& s, const ParticlePaths& p, const CallContext& c, std::span<const std::uint32_t> o,
                 std::uint32_t t, const PreparedTriangle& prep, std::vector<Contact>& out_, std::size_t& cand,
                 std::size_t& cap, bool buffered = true)
      : surface_(s), paths_(p), ctx_(c), order_(o), tri_(t), pt_(prep), planes_(prep), out_(out_),
        candidates_(cand), capped_(cap), buffered_(buffered) {}
  TriangleTester(const TriangleTester&) = delete;
  TriangleTester& operator=(const TriangleTester&) = delete;
  ~TriangleTester() { finish(); }

  void operator()(ParticleRange run) { scan(run.begin, run.end); }

  /// Rejects sorted particles [b, e); the survivors wait in the buffer.
  void scan(std::uint32_t b, std::uint32_t e) {
    for (std::uint32_t s0 = b; s0 < e; s0 += kLanes) scan_block(s0, std::min(kLanes, e - s0));
  }
  /// scan over the blocks of eight particles whose bits are set in m (bit q: particles 8q..8q+7,
  /// those below `count`; every set block holds some): one call for all of a triangle's blocks (a
  /// call per block cost its prologue, epilogue and setup every time: ~4% of a call's
  /// instructions at 8,100 x 13,070).
  void scan_blocks(std::uint32_t m, std::uint32_t count) {
    for (; m != 0; m &= m - 1) {
      const std::uint32_t s0 = 8 * static_cast<std::uint32_t>(__builtin_ctz(m));
      scan_block(s0, std::min(kLanes, count - s0));
    }
  }

  /// Decides every buffered candidate.
  void finish() {
    for (std::uint32_t q = 0; q < count_; q += kLanes) {
      const std::uint32_t len = std::min(kLanes, count_ - q);
      const unsigned lanes = (1u << len) - 1u;
      // Lanes past len are not read (their indices may be stale): they hold zeros.
      using detail::simd::f8;
      using detail::simd::load;
      const std::uint32_t* at = pending_ + q;
      const auto on = f8{0, 1, 2, 3, 4, 5, 6, 7} < static_cast<float>(len);
      const detail::Lanes L{on ? load(coords_[0] + q) : f8{}, on ? load(coords_[1] + q) : f8{},
                            on ? load(coords_[2] + q) : f8{}, on ? load(coords_[3] + q) : f8{},
                            on ? load(coords_[4] + q) : f8{}, on ? load(coords_[5] + q) : f8{}};
      detail::PlaneDistances pd;  // the plane distances, as scan computed them
      (void)(pt_.moving ? detail::may_touch_moving8(planes_, L, pd) : detail::may_touch_static8(planes_, L, pd));
      decide(L, pd, lanes, at);
    }
    candidates_ += count_;
    count_ = 0;
  }

 private:
  static constexpr std::uint32_t kLanes = 8;
  static constexpr std::uint32_t kBuffer = 64;

  /// The reject for sorted particles [s0, s0 + len), len 1..8.
  [[gnu::always_inline]] void scan_block(std::uint32_t s0, std::uint32_t len) {
    const std::uint32_t n = static_cast<std::uint32_t>(paths_.count);
    detail::Lanes L;
    using detail::simd::load, detail::simd::load_n;
    if (s0 + kLanes <= n) {
      L = {load(paths_.x0 + s0), load(paths_.y0 + s0), load(paths_.z0 + s0),
           load(paths_.x1 + s0), load(paths_.y1 + s0), load(paths_.z1 + s0)};
    } else {  // the last block of the array: what exists, the rest is masked off
      L = {load_n(paths_.x0 + s0, len), load_n(paths_.y0 + s0, len), load_n(paths_.z0 + s0, len),
           load_n(paths_.x1 + s0, len), load_n(paths_.y1 + s0, len), load_n(paths_.z1 + s0, len)};
    }
    detail::PlaneDistances pd;
    const unsigned cand =
        (pt_.moving ? detail::may_touch_moving8(planes_, L, pd) : detail::may_touch_static8(planes_, L, pd)) &
        ((1u << len) - 1u);
    if (!buffered_) {  // decided in place: survivors sparse (a wide box, brute's run) or one run only
      if (cand != 0) {
        std::uint32_t seq[kLanes];
        for (std::uint32_t k = 0; k < kLanes; ++k) seq[k] = s0 + k;
        candidates_ += static_cast<std::size_t>(__builtin_popcount(cand));
        decide(L, pd, cand, seq);
      }
      return;
    }
    // Branch-free append: every lane is written, only the candidates advance the cursor.
    using detail::simd::compress_store;
    compress_store(coords_[0] + count_, L.x0, cand);
    compress_store(coords_[1] + count_, L.y0, cand);
    compress_store(coords_[2] + count_, L.z0, cand);
    compress_store(coords_[3] + count_, L.x1, cand);
    compress_store(coords_[4] + count_, L.y1, cand);
    compress_store(coords_[5] + count_, L.z1, cand);
    count_ = static_cast<std::uint32_t>(detail::simd::append_lanes(pending_ + count_, s0, cand) - pending_);
    if (count_ > kBuffer - kLanes) finish();
  }

  /// Decides the candidates `lanes` of L (plane distances pd); lane k is sorted particle idx[k].
  void decide(const detail::Lanes& L, const detail::PlaneDistances& pd, unsigned lanes, const std::uint32_t* idx) {
    if (pt_.moving) {  // the clear ones in SIMD, the rest by the exact test
      exact_tests(lanes & ~detail::clear_moving8(pt_, ctx_, L, pd, lanes), idx);
      return;
    }
    unsigned hit = 0, clear = 0;
    detail::Closest8 end;
    detail::classify_static8(pt_, ctx_, L, pd, lanes, hit, clear, end);
    if (hit != 0) {
      using detail::simd::f8;
      const f8 inv = end.dist > 0.0f ? 1.0f / end.dist : f8{};
      const unsigned still = detail::simd::mask((L.x0 == L.x1) & (L.y0 == L.y1) & (L.z0 == L.z1));
      for (unsigned m = hit; m != 0; m &= m - 1) {
        const int k = __builtin_ctz(m);
        Contact c;
        c.particle = order_[idx[k]];
        c.triangle = tri_;
        c.distance = end.dist[k];
        c.time = (still >> k) & 1u ? 0.0f : 1.0f;
        c.bary = Vec3f(end.b0[k], end.b1[k], end.b2[k]);
        c.direction = Vec3f(end.gx[k] * inv[k], end.gy[k] * inv[k], end.gz[k] * inv[k]);
        out_.push_back(c);
      }
    }
    exact_tests(lanes & ~(hit | clear), idx);
  }

  /// The exact test for the candidates `lanes` (lane k: sorted particle idx[k]).
  void exact_tests(unsigned lanes, const std::uint32_t* idx) {
    for (unsigned m = lanes; m != 0; m &= m - 1) {
      const std::uint32_t s = idx[__builtin_ctz(m)];
      Contact c;
      bool cap = false;
      if (detail::exact_test(surface_, paths_, ctx_, s, tri_, pt_, c, cap)) {
        c.particle = order_[s];
        out_.push_back(c);
      }
      capped_ += cap;
    }
  }

  const TissueSurface& surface_;
  const ParticlePaths& paths_;
  const CallContext& ctx_;
  std::span<const std::uint32_t> order_;
  std::uint32_t tri_;
  const PreparedTriangle& pt_;
  detail::Planes planes_;
  std::vector<Contact>& out_;
  std::size_t& candidates_;
  std::size_t& capped_;
  bool buffered_;
  std::uint32_t pending_[kBuffer];
  alignas(32) float coords_[6][kBuffer + 8];  // the candidates' x0, y0, z0, x1, y1, z1, as pending_
  std::uint32_t count_ = 0;
};

/// Calls f(j, k) for every row of cells (a.x()..b.x(), j, k) of the box a..b (inside a dense grid)
/// whose row holds particles somewhere along x (the grid's row bits: in the still-liver pour a
/// triangle's box crosses ~13 rows of cells for one that holds blood). f returns false to stop.
template <class F>
void for_each_occupied_row(const UniformGrid& grid, const Vec3i& a, const Vec3i& b, F&& f) {
  const int q0 = a.y() >> 6, q1 = b.y() >> 6;
  const std::uint64_t first = ~std::uint64_t{0} << (a.y() & 63), last = ~std::uint64_t{0} >> (63 - (b.y() & 63));
  for (int k = a.z(); k <= b.z(); ++k) {
    const std::uint64_t* w = grid.row_bits(k);
    for (int q = q0; q <= q1; ++q) {
      std::uint64_t bits = w[q] & (q == q0 ? first : ~std::uint64_t{0}) & (q == q1 ? last : ~std::uint64_t{0});
      for (; bits != 0; bits &= bits - 1)
        if (!f((q << 6) + __builtin_ctzll(bits), k)) return;
    }
  }
}

/// The particle runs of the cells that triangle p can reach: its grown box, and in each row of
/// cells only the x-interval where the triangle's slab (plane +- reach) passes, so large tilted
/// triangles do not scan the many cells of their box that lie far from their plane.
/// p's planes must be computed. `binned_slack`: how far the positions the grid binned may lie
/// from the positions the slab tests refer to (the displacement bound).
template <class F>
void visit_triangle(const UniformGrid& grid, const PreparedTriangle& p, const Vec3i& a, const Vec3i& b,
                    float binned_slack, F&& f) {
  const float h = grid.cell_size(), inv_h = 1.0f / h;
  const Vec3f o = grid.origin();
  // Narrowing pays only for boxes at least three cells long in x.
  const bool narrow = !p.always_test && std::fabs(p.nx) > 0.05f && b.x() - a.x() >= 2;
  const float inv_nx = narrow ? 1.0f / p.nx : 0.0f;
  if (!grid.dense()) {
    // A sparse grid has one run per occupied cell anyway; its range walk bounds the work where the
    // box holds more cells than are occupied (cells far smaller than the triangles).
    grid.for_each_cell_in_range(a, b, [&](const OccupiedCell& c) { f(c.particles); });
    return;
  }
  // Only the rows that hold particles (a..b lie inside the grid).
  for_each_occupied_row(grid, a, b, [&](int j, int k) {
    int i0 = a.x(), i1 = b.x();
    if (narrow) {
      // Rows empty over the box's x-range skip the arithmetic below (two loads; without
      // narrowing the run's own lookup makes the same test).
      if (!grid.row_has_particles(i0, i1, j, k)) return true;
      // Range of ny*y + nz*z over the row's cells (a little margin for rounding).
      const float y0 = o.y() + j * h, z0 = o.z() + k * h;
      const float ylo = std::min(p.ny * y0, p.ny * (y0 + h)), yhi = std::max(p.ny * y0, p.ny * (y0 + h));
      const float zlo = std::min(p.nz * z0, p.nz * (z0 + h)), zhi = std::max(p.nz * z0, p.nz * (z0 + h));
      const float slack = 1e-3f * h;
      // nx * x must lie in [nd - R - (yhi + zhi), nd + R - (ylo + zlo)].
      const float R = p.reach + binned_slack;
      const float lo_v = p.nd - R - (yhi + zhi) - slack, hi_v = p.nd + R - (ylo + zlo) + slack;
      float xa = lo_v * inv_nx, xb = hi_v * inv_nx;
      if (xa > xb) std::swap(xa, xb);
      // Clamped before the conversion: a nearly vertical plane gives huge x-ranges.
      i0 = std::max(i0, static_cast<int>(std::max(std::floor((xa - o.x()) * inv_h), -2.0f)) - 1);
      i1 = std::min(i1, static_cast<int>(std::min(std::floor((xb - o.x()) * inv_h), 4.0e6f)) + 1);
      if (i0 > i1) return true;
    }
    grid.for_each_run_in_row(i0, i1, j, k, f);
    return true;
  });
}

Status check_inputs(const UniformGrid& grid, const ParticlePaths& paths, const DetectSettings& s) {
  if (paths.count != grid.particle_count())
    return Status::error("collision: " + std::to_string(paths.count) + " particle paths for a grid of " +
                         std::to_string(grid.particle_count()) + " particles");
  if (!(s.radius >= 0.0f) || !std::isfinite(s.radius))
    return Status::error("collision: particle radius must be finite and >= 0");
  if (!std::isfinite(s.max_displacement))
    return Status::error("collision: max_displacement must be finite");
  return {};
}

/// What every detector does around its own search: input checks, the call's preparation (all
/// triangles, or only the call's scalars when the search prepares triangles itself), timing,
/// thread-local contact buffers, and the sorted merge. `setup()` runs once before the parallel
/// region (returns Status); `search(out, candidates, capped)` runs in every thread of it and
/// holds its own `omp for`.
class DetectorBase : public CollisionDetector {
 protected:
  template <class Setup, class Search>
  Status run(const UniformGrid& grid, const ParticlePaths& paths, const TissueSurface& surface,
             const DetectSettings& s, bool prepare_triangles, std::vector<Contact>& contacts, DetectStats& st,
             Setup&& setup, Search&& search) {
    // Every error leaves `contacts` empty (not the last call's).
    auto fail = [&contacts](Status e) {
      contacts.clear();
      return e;
    };
    if (Status e = check_inputs(grid, paths, s); !e) return fail(e);
    // A call's work per particle is several SPH passes' (the triangles near it are prepared and
    // tested too): both threads from ~256 particles. Demo pour on the moving liver, one call:
    // 609 / 924 / 1,554 particles 0.28 / 0.57 / 0.56 ms on one thread, 0.17 / 0.32 / 0.31 on two.
    const int threads = threads_for(s.threads, 4 * paths.count);
    const double t0 = omp_get_wtime();
    if (prepare_triangles)
      detail::prepare(surface, paths, grid.particle_bounds(), s, threads, ctx_);
    else
      detail::prepare_call(paths, grid.particle_bounds(), s, threads, ctx_);
    if (!std::isfinite(ctx_.max_disp))  // s.max_displacement is finite: the paths gave this one
      return fail(Status::error(
          "collision: a particle's start or end position is NaN or infinite, or the two lie so far apart "
          "that their distance overflows"));
    st.skipped_degenerate = surface.degenerate_count();
    const double t1 = omp_get_wtime();
    st.prepare_ms += 1e3 * (t1 - t0);
    col_.reset(threads);
    // `contacts` keeps its entries until finish overwrites every one of them: a resize from
    // empty would first construct each 40-byte contact (~0.6 MB at 15,600 contacts).
    if (paths.count > 0 && surface.triangle_count() > 0) {
      if (Status e = setup(); !e) return fail(e);
#pragma omp parallel num_threads(threads)
      {
        const int tid = omp_get_thread_num();
        std::size_t cand = 0, cap = 0;
        search(col_.per_thread[tid], cand, cap);
        col_.candidates[tid] = cand;
        col_.capped[tid] = cap;
      }
    }
    st.search_ms += 1e3 * (omp_get_wtime() - t1);
    col_.finish(contacts, st, paths.count, surface.triangle_count());
    return {};
  }
  static Status no_setup() { return {}; }

  CallContext ctx_;
  Collector col_;
};

// ---------------------------------------------------------------------------------------------
class ReusedDetector final : public DetectorBase {
 public:
  DetectorKind kind() const override { return DetectorKind::Reused; }
  Status detect(const UniformGrid& grid, const ParticlePaths& paths, const TissueSurface& surface,
                const DetectSettings& s, std::vector<Contact>& contacts, DetectStats& st) override {
    // No per-triangle pass of its own: each triangle's box, planes and tests are made in one go
    // by the thread that visits it (a still surface's planes are kept across calls).
    const auto order = grid.order();
    const auto tri_order = surface.spatial_order();
    const std::int64_t m = static_cast<std::int64_t>(surface.triangle_count());
    // Triangles in their spatial order, in chunks: a chunk's box (its distinct vertices at both
    // ends of the step) is small, and most chunks of an organ lie far from the blood and are skipped
    // whole before any per-triangle work.
    constexpr std::int64_t kChunk = TissueSurface::kChunk;
    const std::int64_t chunks = (m + kChunk - 1) / kChunk;
    const auto chunk_start = surface.chunk_vertex_start();
    const auto chunk_verts = surface.chunk_vertices();
    DetectSettings s2 = s;
    mark_fast_particles(grid, paths, s, s2);
    if (surface.still()) keep_planes_of(surface);
    const bool split = fast_.active;
    local_.resize(static_cast<std::size_t>(resolve_threads(s.threads)));  // at least the search's threads
    auto search = [&](std::vector<Contact>& out, std::size_t& cand, std::size_t& cap) {
      const Vec3f* V1 = surface.vertices().data();
      const Vec3f* V0 = surface.previous_vertices().data();
      const bool still = surface.still();
      // A still surface's corners in the triangles' spatial order and its chunks' boxes: read in
      // sequence.
      const Vec3f* C = still ? surface.still_corners().data() : nullptr;
      const Aabb* chunk_boxes = still ? surface.still_chunk_boxes().data() : nullptr;
      // The step-wide margin: at least every triangle's own.
      const float grow = static_cast<float>(ctx_.radius) + ctx_.max_disp + ctx_.margin;
#pragma omp for schedule(dynamic, 8)
      for (std::int64_t ch = 0; ch < chunks; ++ch) {
        const std::int64_t e = std::min(m, (ch + 1) * kChunk);
        // The chunk's box: a still surface's, or its distinct vertices at both ends of the step.
        Aabb box;
        if (C) {
          box = chunk_boxes[ch];
        } else {
          for (std::uint32_t q = chunk_start[ch]; q < chunk_start[ch + 1]; ++q) {
            box.extend(V1[chunk_verts[q]]);
            if (!still) box.extend(V0[chunk_verts[q]]);
          }
        }
        const Vec3f lo = box.lo - Vec3f::Constant(grow), hi = box.hi + Vec3f::Constant(grow);
        const Aabb& pb = ctx_.reach_bounds;
        if ((lo.array() > pb.hi.array()).any() || (hi.array() < pb.lo.array()).any()) continue;
        Vec3i a, b;
        // The displacement bound of the particles binned near the chunk: every particle that can
        // reach one of its triangles is binned in a block within the full bound of the chunk's
        // box, so the largest displacement of those blocks' particles bounds them all (the slow
        // ones' bound where none of them is fast). The box it gives is the one tested for blood.
        float chunk_disp = ctx_.max_disp;
        if (split) {
          // No particle even in the full box: no need for the bound (a loop over its blocks).
          if (!grid.box_may_hold_particles(lo, hi, a, b)) continue;
          chunk_disp = fast_.bound(a, b);
        }
        const Vec3f chunk_cut = Vec3f::Constant(ctx_.max_disp - chunk_disp);
        if (!grid.box_may_hold_particles(lo + chunk_cut, hi - chunk_cut, a, b)) continue;
        // A chunk with few enough particles in its box (all but the densest) copies them out
        // once, and its triangles test those; the others walk the rows of their own boxes.
        ChunkParticles& cp = local_[omp_get_thread_num()];
        const bool gathered = grid.dense() && cp.gather(grid, paths, order, a, b, lo + chunk_cut, hi - chunk_cut);
        if (gathered && cp.count == 0) continue;
        // Batched where the box is tight (survivors dense among its runs); a box grown by a
        // fast particle's reach sees mostly empty blocks, decided in place (2% faster there).
        const bool buffered = chunk_disp <= static_cast<float>(ctx_.radius);
        const ParticlePaths local = gathered ? cp.paths() : ParticlePaths{};  // testers keep a reference
        for (std::int64_t k = ch * kChunk; k < e; ++k) {
          const std::uint32_t t = tri_order[k];
          PreparedTriangle p;
          // Its corners at the end (e1) and start (e0) of the step.
          Vec3f c1[3], c0[3];
          const Vec3f *e1 = c1, *e0 = c0;
          if (C) e1 = e0 = C + 3 * k;
          else detail::triangle_corners(surface, t, c1, c0);
          detail::prepare_triangle(surface, ctx_, t, e1, e0, p);
          if (!p.active) continue;
          // Its box grown by the chunk's displacement bound must meet the box of one of the
          // chunk's blocks of particles, or (not gathered) an occupied block of cells (the grid's
          // coarse summary).
          // (A bound of the blocks in reach of each triangle cut the rows visited by another 12%
          // in the pour but cost more in its block loop than it saved: bench realtime's collision
          // 0.85-0.88 ms per step against 0.81-0.83 with the chunk's bound.)
          const Vec3f tlo = p.lo + chunk_cut, thi = p.hi - chunk_cut;
          const std::uint32_t near = gathered ? cp.blocks_near(tlo, thi) : 0;
          if (gathered ? near == 0 : !grid.box_may_hold_particles(tlo, thi, a, b)) continue;
          // A moving triangle's reject reach holds the particles' displacement bound too.
          if (p.moving) p.reach -= chunk_cut.x();
          if (C) still_planes(k, e1, p);
          else detail::compute_planes(e1, e0, p);
          if (gathered) {
            TriangleTester tester(surface, local, ctx_, cp.caller_order(), t, p, out, cand, cap, buffered);
            tester.scan_blocks(near, cp.count);
          } else {
            TriangleTester tester(surface, paths, ctx_, order, t, p, out, cand, cap, buffered);
            visit_triangle(grid, p, a, b, chunk_disp, tester);
          }
        }
      }
    };
    return run(grid, paths, surface, s2, /*prepare_triangles=*/false, contacts, st, no_setup, search);
  }

 private:
  /// Per block of 4 x 4 x 4 grid cells: the largest displacement of
  /// the particles binned in it where one of them is "fast", i.e. moved more than `slow` (the
  /// particle radius) in the step. A few fast particles (a falling stream) set the step's
  /// displacement bound, by which every triangle's box would have to grow to catch every particle
  /// that may have crossed it: ~8 mm for blood falling at 2-3 m/s, where most blood moves under a
  /// radius (still-liver pour: 18% of the particles' steps over r, 6% over 4 r). The triangles of
  /// a chunk grow their boxes only by the bound of the blocks within the chunk's full reach (the
  /// slow particles' where none is fast): every particle that can reach them is binned in one of
  /// those blocks. In the pour that cut the rows of cells the triangles' boxes visit by 40% and
  /// their blocks of lanes by 35% against a bound that was either the slow or the full one (with
  /// blocks of 2 x 2 x 2 cells). Blocks of 4 x 4 x 4 cells bound a little less tightly (rows
  /// -32%, blocks of lanes -26%; squashed liver: 15,361 candidates per step against 14,372) but
  /// the chunk's query reads ~8x fewer of them: bench realtime's collision 0.69 / 0.70 ms per
  /// step against 0.78 / 0.72 on the still liver, 1.53 / 1.37 against 1.76 / 1.42 on the
  /// squashed one (8 x 8 x 8 cells: 0.82 / 0.83 and 1.53 / 1.55).
  struct FastBlocks {
    static constexpr int kShift = 2;  // blocks of 4 x 4 x 4 cells
    bool active = false;
    float slow = 0.0f;
    std::vector<float> block_disp;  // x fastest; 0 where no particle is fast
    Vec3i dims = Vec3i::Zero();     // blocks per axis
    /// Index of block (i, j, k) in block_disp.
    std::size_t index(int i, int j, int k) const {
      return static_cast<std::size_t>(i) +
             static_cast<std::size_t>(dims.x()) * (static_cast<std::size_t>(j) + static_cast<std::size_t>(dims.y()) * k);
    }
    std::size_t block_of(const Vec3i& cell) const {
      return index(cell.x() >> kShift, cell.y() >> kShift, cell.z() >> kShift);
    }
    /// The displacement bound of the particles binned in cells a..b (clamped to the grid): the
    /// largest over their blocks, at least the slow particles' bound.
    float bound(const Vec3i& a, const Vec3i& b) const {
      constexpr int s = kShift;
      float m = slow;
      for (int k = a.z() >> s; k <= b.z() >> s; ++k)
        for (int j = a.y() >> s; j <= b.y() >> s; ++j) {
          const float* row = block_disp.data() + index(0, j, k);
          for (int i = a.x() >> s; i <= b.x() >> s; ++i) m = std::max(m, row[i]);
        }
      return m;
    }
  };
  /// When the caller leaves the displacement bound to the detector (s.max_displacement < 0): one
  /// pass over the paths finds it (as prepare_call would, into s2) and the blocks' bounds.
  void mark_fast_particles(const UniformGrid& grid, const ParticlePaths& paths, const DetectSettings& s,
                           DetectSettings& s2) {
    fast_.active = false;
    if (!(s.max_displacement < 0.0f) || !grid.dense() || paths.count == 0 || paths.count != grid.particle_count() ||
        !(s.radius > 0.0f))
      return;
    const auto cells = grid.occupied_cells();
    const std::int64_t nc = static_cast<std::int64_t>(cells.size());
    fast_.slow = s.radius;
    fast_.dims = (grid.dims().array() + ((1 << FastBlocks::kShift) - 1)) / (1 << FastBlocks::kShift);
    fast_.block_disp.assign(static_cast<std::size_t>(fast_.dims.prod()), 0.0f);
    const float slow2 = fast_.slow * fast_.slow;
    float m = 0.0f;
    bool finite = true;  // std::max passes a NaN over: caught apart
    // Both threads from a few thousand particles (the other thread would wait for this pass
    // anyway): bench realtime's still liver, three alternating runs, collision 0.404-0.407 ms per
    // step against 0.417-0.423 with this pass on one thread below 50,000 particles.
    const int threads = threads_for(s.threads, paths.count);
#pragma omp parallel for num_threads(threads) reduction(max : m) reduction(&& : finite) schedule(static) \
    if (paths.count > 4096)
    for (std::int64_t q = 0; q < nc; ++q) {
      float cm = 0.0f;
      for (std::uint32_t i = cells[q].particles.begin; i < cells[q].particles.end; ++i) {
        const float d2 = detail::squared_displacement(paths, i);
        cm = std::max(cm, d2);
        finite = finite && d2 <= std::numeric_limits<float>::max();
      }
      if (cm > slow2) {
        // Threads may raise the same block at once: a compare-exchange maximum (cm > 0).
        std::atomic_ref<float> d(fast_.block_disp[fast_.block_of(cells[q].coords)]);
        const float v = std::sqrt(cm);
        for (float cur = d.load(std::memory_order_relaxed); cur < v && !d.compare_exchange_weak(cur, v);) {
        }
      }
      m = std::max(m, cm);
    }
    if (!finite) return;  // s2 leaves the bound to prepare_call, which finds the same and fails the call
    s2.max_displacement = std::sqrt(m);
    fast_.active = m > slow2;
  }

  FastBlocks fast_;

  /// The particles whose end positions lie in a chunk's grown box, copied out of the grid's runs
  /// (SoA, padded to whole blocks of eight, with each block's box): the chunk's triangles test
  /// the blocks whose boxes meet theirs, instead of each walking the rows of cells of its own box
  /// and testing whole cells' runs. 8,100 x 13,070, one thread: instructions per call 9.85M ->
  /// 8.37M, mispredicted branches 42.9k -> 23.0k (cachegrind), the same contacts (slightly fewer
  /// candidates reach the classification: the copy is cut to the chunk's box, not to whole cells).
  /// (Box tests block by block in a branch were slower than the row walk they replaced: each
  /// mispredicted; hence the block masks in SIMD. A chunk holds up to 16 triangles, whose boxes
  /// span ~3 cells; a chunk of the 1M-particle pool holds hundreds of particles, whose blocks
  /// mostly miss a given triangle's box: beyond kMax the rows of cells narrowed by each
  /// triangle's slab do better.)
  struct ChunkParticles {
    static constexpr std::uint32_t kMax = 256;
    static constexpr int kBlocks = kMax / 8;  // block boxes, in whole vectors of eight
    static_assert(kBlocks % 8 == 0 && kBlocks <= 32, "block masks of 32 bits");
    alignas(32) float f[6][kMax];              // x0, y0, z0, x1, y1, z1
    alignas(32) float bb[6][kBlocks];          // block q's end positions: low (bb[c]), high (bb[3 + c])
    std::uint32_t idx[kMax + 8];               // sorted indices (append_lanes writes 8 at once)
    std::uint32_t order[kMax];                 // the caller's indices
    std::uint32_t count = 0;

    ParticlePaths paths() const { return {f[0], f[1], f[2], f[3], f[4], f[5], (count + 7u) & ~7u}; }
    std::span<const std::uint32_t> caller_order() const { return {order, count}; }
    /// Bit q set: block q holds particles and its box meets [tlo, thi]. (The empty blocks' boxes
    /// meet nothing finite; the mask makes sure, so that TriangleTester::scan_blocks never sees a
    /// block past the copy.)
    std::uint32_t blocks_near(const Vec3f& tlo, const Vec3f& thi) const {
      using namespace detail::simd;
      std::uint32_t m = 0;
      // Only the vectors of eight blocks that hold particles (a chunk's copy holds ~60 at 8,100 x
      // 13,070: one vector of the four; callgrind: 1.1% fewer instructions per call).
      const int used = static_cast<int>((count + 63u) / 64u) * 8;
      for (int o = 0; o < used; o += 8) {
        const auto in = (load(bb[0] + o) <= splat(thi.x())) & (load(bb[3] + o) >= splat(tlo.x())) &
                        (load(bb[1] + o) <= splat(thi.y())) & (load(bb[4] + o) >= splat(tlo.y())) &
                        (load(bb[2] + o) <= splat(thi.z())) & (load(bb[5] + o) >= splat(tlo.z()));
        m |= mask(in) << o;
      }
      const std::uint32_t blocks = (count + 7u) / 8u;
      return blocks < 32 ? m & ((1u << blocks) - 1u) : m;
    }

    /// The particles of cells a..b (a dense grid's) whose end positions lie in [blo, bhi]; false
    /// if more than kMax do. Every particle that can touch a triangle of the chunk ends within
    /// r + its displacement + margin of it, so inside the chunk's box grown by as much.
    bool gather(const UniformGrid& grid, const ParticlePaths& p, std::span<const std::uint32_t> ord, const Vec3i& a,
                const Vec3i& b, const Vec3f& blo, const Vec3f& bhi) {
      using namespace detail::simd;
      count = 0;
      const std::uint32_t n = static_cast<std::uint32_t>(p.count);
      const f8 lx = splat(blo.x()), ly = splat(blo.y()), lz = splat(blo.z());
      const f8 hx = splat(bhi.x()), hy = splat(bhi.y()), hz = splat(bhi.z());
      bool fits = true;
      for_each_occupied_row(grid, a, b, [&](int j, int k) {
        grid.for_each_run_in_row(a.x(), b.x(), j, k, [&](ParticleRange r) {
          for (std::uint32_t s0 = r.begin; s0 < r.end && fits; s0 += 8) {
            const std::uint32_t len = std::min<std::uint32_t>(8, r.end - s0);
            f8 x, y, z;
            if (s0 + 8 <= n) x = load(p.x1 + s0), y = load(p.y1 + s0), z = load(p.z1 + s0);
            else x = load_n(p.x1 + s0, len), y = load_n(p.y1 + s0, len), z = load_n(p.z1 + s0, len);  // the arrays' end
            const unsigned in =
                mask((x >= lx) & (x <= hx) & (y >= ly) & (y <= hy) & (z >= lz) & (z <= hz)) & ((1u << len) - 1u);
            fits = count + static_cast<std::uint32_t>(__builtin_popcount(in)) <= kMax;
            if (fits) count = static_cast<std::uint32_t>(append_lanes(idx + count, s0, in) - idx);
          }
        });
        return fits;
      });
      if (!fits) return false;
      const float* src[6] = {p.x0, p.y0, p.z0, p.x1, p.y1, p.z1};
      constexpr float kBig = std::numeric_limits<float>::max();
      for (int c = 0; c < 3; ++c)
        for (int q = 0; q < kBlocks; ++q) bb[c][q] = kBig, bb[3 + c][q] = -kBig;  // empty blocks meet nothing
      for (std::uint32_t q = 0; q < count; ++q) {
        const std::uint32_t s = idx[q];
        for (int c = 0; c < 6; ++c) f[c][q] = src[c][s];
        order[q] = ord[s];
        for (int c = 0; c < 3; ++c) {
          bb[c][q / 8] = std::min(bb[c][q / 8], f[3 + c][q]);
          bb[3 + c][q / 8] = std::max(bb[3 + c][q / 8], f[3 + c][q]);
        }
      }
      for (std::uint32_t q = count; q < ((count + 7u) & ~7u); ++q)  // the last block's free lanes
        for (int c = 0; c < 6; ++c) f[c][q] = 0.0f;
      return true;
    }
  };
  std::vector<CacheAligned<ChunkParticles>> local_;

  /// A still surface's plane data in its triangles' spatial order, made when a call first needs
  /// them and kept while its shape does (the geometry version, which no other shape or surface
  /// shares). Each call made them again for every triangle near blood: 8,100 x 13,070, one
  /// thread, ~0.09 of 1.35 ms per call; in alternating runs on 2 threads 3-19% per call.
  struct StillPlanes {
    std::uint64_t geometry = 0;            // the shape they belong to (0: none yet)
    std::vector<detail::PlaneData> data;
    /// float_plane_data's scale (> 0: a well-shaped triangle has edges); -1: double precision;
    /// 0: not made yet.
    std::vector<float> scale;
  } planes_;
  void keep_planes_of(const TissueSurface& surface) {
    // The same version is the same shape of the same triangle list (set_mesh changes it too).
    if (planes_.geometry == surface.geometry_version()) return;
    planes_.geometry = surface.geometry_version();
    planes_.data.resize(surface.triangle_count());
    planes_.scale.assign(surface.triangle_count(), 0.0f);
  }
  /// compute_planes for the triangle at place k of the spatial order of a still surface (corners
  /// e1): its kept planes, the same compute_planes would make. (Each place belongs to one chunk,
  /// which one thread visits.)
  void still_planes(std::int64_t k, const Vec3f* e1, PreparedTriangle& p) {
    detail::PlaneData& d = planes_.data[k];
    float& scale = planes_.scale[k];
    if (scale == 0.0f && !detail::float_plane_data(e1, d, scale)) {
      detail::double_plane_data(e1, d);
      scale = -1.0f;
    }
    if (scale < 0.0f || detail::float_planes_ok(scale, p.margin)) static_cast<detail::PlaneData&>(p) = d;
    else detail::double_plane_data(e1, p);  // a margin too small for the float planes
    p.planes_ready = true;
  }
};

// ---------------------------------------------------------------------------------------------
class PaperDetector final : public DetectorBase {
 public:
  DetectorKind kind() const override { return DetectorKind::Paper; }
  Status detect(const UniformGrid& grid, const ParticlePaths& paths, const TissueSurface& surface,
                const DetectSettings& s, std::vector<Contact>& contacts, DetectStats& st) override {
    const auto order = grid.order();
    const auto V = surface.vertices();
    const auto F = surface.triangles();
    const std::int64_t m = static_cast<std::int64_t>(F.size());
    auto search = [&](std::vector<Contact>& out, std::size_t& cand, std::size_t& cap) {
#pragma omp for schedule(dynamic, 64)
      for (std::int64_t t = 0; t < m; ++t) {
        if (!ctx_.tris[t].active) continue;
        // The paper: a triangle belongs to the cells of its vertices; a vertex outside the
        // fluid's grid is excluded.
        std::array<Vec3i, 3> cells;
        int nc = 0;
        for (int k = 0; k < 3; ++k) {
          const Vec3i c = grid.cell_of(V[F[t][k]]);
          if (!grid.inside(c)) continue;
          if (std::find(cells.begin(), cells.begin() + nc, c) == cells.begin() + nc) cells[nc++] = c;
        }
        if (nc == 0) continue;
        detail::compute_planes(surface, ctx_, static_cast<std::uint32_t>(t));
        TriangleTester tester(surface, paths, ctx_, order, static_cast<std::uint32_t>(t), ctx_.tris[t], out, cand,
                              cap);
        for (int k = 0; k < nc; ++k) {
          const ParticleRange r = grid.particles_of(cells[k]);
          if (!r.empty()) tester(r);
        }
      }
    };
    return run(grid, paths, surface, s, /*prepare_triangles=*/true, contacts, st, no_setup, search);
  }
};

// ---------------------------------------------------------------------------------------------
class StandaloneDetector final : public DetectorBase {
 public:
  DetectorKind kind() const override { return DetectorKind::Standalone; }
  Status detect(const UniformGrid& nnps, const ParticlePaths& paths, const TissueSurface& surface,
                const DetectSettings& s, std::vector<Contact>& contacts, DetectStats& st) override {
    ParticlePaths own_paths;
    // A conventional spatial partition: its own grid (cell = the NNPS cell size) over the
    // particles' end positions, and every triangle binned into the cells its grown box overlaps.
    // The boxes are grown by r + the displacement bound, so they hold every end position that
    // can touch the triangle.
    auto setup = [&]() -> Status {
      GridSettings gs;
      gs.cell_size = nnps.cell_size();
      gs.threads = s.threads;
      if (Status e = own_.build(paths.x1, paths.y1, paths.z1, paths.count, gs); !e) return e;
      pairs_.clear();
      const std::int64_t m = static_cast<std::int64_t>(ctx_.tris.size());
      for (std::int64_t t = 0; t < m; ++t) {
        const PreparedTriangle& p = ctx_.tris[t];
        if (!p.active) continue;
        const std::size_t before = pairs_.size();
        own_.for_each_cell_in_box(p.lo, p.hi, [&](const OccupiedCell& c) {
          pairs_.push_back({c.particles.begin, c.particles.end, static_cast<std::uint32_t>(t)});
        });
        // Planes now: the parallel pass below visits one triangle from several threads.
        if (pairs_.size() > before) detail::compute_planes(surface, ctx_, static_cast<std::uint32_t>(t));
      }
      std::sort(pairs_.begin(), pairs_.end(), [](const CellTriangle& a, const CellTriangle& b) {
        return a.begin != b.begin ? a.begin < b.begin : a.triangle < b.triangle;
      });
      // own_.order() maps its sorted index to the paths index; map on to the caller's index.
      composed_.resize(paths.count);
      for (std::size_t k = 0; k < paths.count; ++k) composed_[k] = nnps.order()[own_.order()[k]];
      sorted_.resize(6 * paths.count);
      const float* src[6] = {paths.x0, paths.y0, paths.z0, paths.x1, paths.y1, paths.z1};
      for (int f = 0; f < 6; ++f)
        for (std::size_t k = 0; k < paths.count; ++k) sorted_[f * paths.count + k] = src[f][own_.order()[k]];
      const std::size_t n = paths.count;
      own_paths = {sorted_.data(), sorted_.data() + n, sorted_.data() + 2 * n,
                   sorted_.data() + 3 * n, sorted_.data() + 4 * n, sorted_.data() + 5 * n, n};
      return {};
    };
    auto search = [&](std::vector<Contact>& out, std::size_t& cand, std::size_t& cap) {
      const std::int64_t np = static_cast<std::int64_t>(pairs_.size());
#pragma omp for schedule(dynamic, 256)
      for (std::int64_t k = 0; k < np; ++k) {
        TriangleTester tester(surface, own_paths, ctx_, composed_, pairs_[k].triangle, ctx_.tris[pairs_[k].triangle],
                              out, cand, cap, /*buffered=*/false);
        tester.scan(pairs_[k].begin, pairs_[k].end);
      }
    };
    return run(nnps, paths, surface, s, /*prepare_triangles=*/true, contacts, st, setup, search);
  }

 private:
  UniformGrid own_;
  struct CellTriangle {
    std::uint32_t begin, end, triangle;  // a cell's particle run and one triangle binned in it
  };
  std::vector<CellTriangle> pairs_;
  std::vector<std::uint32_t> composed_;
  std::vector<float> sorted_;
};

// ---------------------------------------------------------------------------------------------
class BruteDetector final : public DetectorBase {
 public:
  DetectorKind kind() const override { return DetectorKind::Brute; }
  Status detect(const UniformGrid& grid, const ParticlePaths& paths, const TissueSurface& surface,
                const DetectSettings& s, std::vector<Contact>& contacts, DetectStats& st) override {
    const auto order = grid.order();
    const std::int64_t m = static_cast<std::int64_t>(surface.triangle_count());
    auto search = [&](std::vector<Contact>& out, std::size_t& cand, std::size_t& cap) {
#pragma omp for schedule(dynamic, 16)
      for (std::int64_t t = 0; t < m; ++t) {
        if (!ctx_.tris[t].active) continue;
        detail::compute_planes(surface, ctx_, static_cast<std::uint32_t>(t));
        // One run of every particle, nearly all rejected: decided in place.
        TriangleTester(surface, paths, ctx_, order, static_cast<std::uint32_t>(t), ctx_.tris[t], out, cand, cap,
                       /*buffered=*/false)
            .scan(0, static_cast<std::uint32_t>(paths.count));
      }
    };
    return run(grid, paths, surface, s, /*prepare_triangles=*/true, contacts, st, no_setup, search);
  }
};

}  // namespace

std::string_view detector_name(DetectorKind k) {
  switch (k) {
    case DetectorKind::Reused: return "reused";
    case DetectorKind::Paper: return "paper";
    case DetectorKind::Standalone: return "standalone";
    case DetectorKind::Brute: return "brute";
  }
  return "?";
}

std::optional<DetectorKind> parse_detector(std::string_view name) {
  for (DetectorKind k : {DetectorKind::Reused, DetectorKind::Paper, DetectorKind::Standalone, DetectorKind::Brute})
    if (detector_name(k) == name) return k;
  return std::nullopt;
}

std::unique_ptr<CollisionDetector> make_detector(DetectorKind kind) {
  switch (kind) {
    case DetectorKind::Reused: return std::make_unique<ReusedDetector>();
    case DetectorKind::Paper: return std::make_unique<PaperDetector>();
    case DetectorKind::Standalone: return std::make_unique<StandaloneDetector>();
    case DetectorKind::Brute: return std::make_unique<BruteDetector>();
  }
  return nullptr;
}

float paper_cell_size(float support, const TissueSurface& surface) {
  const auto V = surface.vertices();
  const auto F = surface.triangles();
  if (F.empty()) return support;
  double sum = 0.0;
  for (const Triangle& f : F) {
    const Vec3f lo = V[f[0]].cwiseMin(V[f[1]]).cwiseMin(V[f[2]]);
    const Vec3f hi = V[f[0]].cwiseMax(V[f[1]]).cwiseMax(V[f[2]]);
    sum += (hi - lo).sum() / 3.0;
  }
  return static_cast<float>(0.5 * (support + sum / static_cast<double>(F.size())));
}

}  // namespace hemo
