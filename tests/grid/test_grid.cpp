#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "hemo/neighbors.hpp"
#include "workloads.hpp"

using namespace hemo;

namespace {

struct Cloud {
  std::vector<float> x, y, z;
  void add(float a, float b, float c) {
    x.push_back(a);
    y.push_back(b);
    z.push_back(c);
  }
  std::size_t size() const { return x.size(); }
};

Cloud random_cloud(std::size_t n, float extent, std::uint32_t seed) {
  Cloud c;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, extent);
  for (std::size_t i = 0; i < n; ++i) c.add(u(rng), u(rng), u(rng));
  return c;
}

/// Neighbour sets from the grid, mapped back to the caller's indices and sorted.
std::vector<std::vector<std::uint32_t>> grid_neighbors(const Cloud& c, float cell, float radius,
                                                       std::uint64_t max_dense = 0, int threads = 0,
                                                       bool* dense = nullptr, bool lattice = false) {
  UniformGrid g;
  GridSettings s;
  s.cell_size = cell;
  s.max_dense_cells = max_dense;
  s.threads = threads;
  s.lattice_origin = lattice;
  EXPECT_TRUE(g.build(c.x.data(), c.y.data(), c.z.data(), c.size(), s).ok());
  if (dense) *dense = g.dense();
  NeighborList nl;
  nl.build(g, radius, threads);
  std::vector<std::vector<std::uint32_t>> out(c.size());
  for (std::uint32_t s2 = 0; s2 < c.size(); ++s2)
    for (std::uint32_t t : nl.of(s2)) out[g.order()[s2]].push_back(g.order()[t]);
  for (auto& v : out) std::sort(v.begin(), v.end());
  return out;
}

void expect_matches_brute_force(const Cloud& c, float cell, float radius, std::uint64_t max_dense = 0) {
  std::vector<std::vector<std::uint32_t>> brute;
  brute_force_neighbors(c.x.data(), c.y.data(), c.z.data(), c.size(), radius, brute);
  const auto grid = grid_neighbors(c, cell, radius, max_dense);
  ASSERT_EQ(grid.size(), brute.size());
  for (std::size_t i = 0; i < c.size(); ++i) ASSERT_EQ(grid[i], brute[i]) << "particle " << i;
}

}  // namespace

TEST(Grid, NeighboursEqualBruteForceOnRandomSets) {
  for (std::uint32_t seed = 1; seed <= 5; ++seed) {
    const Cloud c = random_cloud(1500, 0.05f, seed);
    expect_matches_brute_force(c, 0.004f, 0.004f);
  }
}

TEST(Grid, NeighboursEqualBruteForceOnJitteredLatticeInRandomOrder) {
  const auto p = apps::jittered_lattice(3000, 0.002f, 0.1f, 3, true);
  Cloud c{p.x, p.y, p.z};
  expect_matches_brute_force(c, 0.004f, 0.004f);
}

TEST(Grid, ParticlesExactlyOnCellFaces) {
  // Lattice spacing = cell size / 2: every other plane of particles lies exactly on cell faces,
  // and pairs at exactly the radius must be excluded the same way as by the oracle.
  Cloud c;
  const float h = 0.25f;  // exact in binary
  for (int i = 0; i < 12; ++i)
    for (int j = 0; j < 12; ++j)
      for (int k = 0; k < 6; ++k) c.add(0.125f * i, 0.125f * j, 0.125f * k);
  expect_matches_brute_force(c, h, h);
  // At least one pair lies at exactly the radius: make sure the test means something.
  UniformGrid g;
  ASSERT_TRUE(g.build(c.x.data(), c.y.data(), c.z.data(), c.size(), {h}).ok());
  EXPECT_EQ(g.cell_of(Vec3f(0.25f, 0.0f, 0.0f)).x(), 1);
}

TEST(Grid, EmptyAndSingleParticle) {
  Cloud empty;
  UniformGrid g;
  ASSERT_TRUE(g.build(nullptr, nullptr, nullptr, 0, {0.01f}).ok());
  EXPECT_EQ(g.particle_count(), 0u);
  EXPECT_TRUE(g.occupied_cells().empty());
  NeighborList nl;
  nl.build(g, 0.01f);
  EXPECT_EQ(nl.particle_count(), 0u);
  int visited = 0;
  g.for_each_cell_in_box(Vec3f::Constant(-1), Vec3f::Constant(1), [&](const OccupiedCell&) { ++visited; });
  EXPECT_EQ(visited, 0);

  Cloud one;
  one.add(0.3f, -0.2f, 5.0f);
  expect_matches_brute_force(one, 0.01f, 0.01f);
  ASSERT_TRUE(g.build(one.x.data(), one.y.data(), one.z.data(), 1, {0.01f}).ok());
  EXPECT_EQ(g.dims(), Vec3i(1, 1, 1));
  EXPECT_EQ(g.particles_of(Vec3i(0, 0, 0)).size(), 1u);
}

TEST(Grid, FarOutlierSwitchesToSparseModeWithSameAnswers) {
  Cloud c = random_cloud(2000, 0.05f, 11);
  c.add(1000.0f, -500.0f, 300.0f);  // a particle flung a kilometre away
  c.add(1000.001f, -500.0f, 300.0f); // ... with a neighbour of its own
  bool dense = true;
  grid_neighbors(c, 0.004f, 0.004f, 0, 0, &dense);
  EXPECT_FALSE(dense) << "a dense grid over 1 km at 4 mm cells would hold 1e16 cells";
  expect_matches_brute_force(c, 0.004f, 0.004f);
}

TEST(Grid, SparseAndDenseModesAgree) {
  const Cloud c = random_cloud(2000, 0.03f, 5);
  bool dense = false;
  const auto a = grid_neighbors(c, 0.003f, 0.003f, 0, 0, &dense);
  EXPECT_TRUE(dense);
  const auto b = grid_neighbors(c, 0.003f, 0.003f, /*max_dense=*/10, 0, &dense);
  EXPECT_FALSE(dense);
  EXPECT_EQ(a, b);
}

TEST(Grid, RadiusLargerThanCellScansMoreCells) {
  const Cloud c = random_cloud(1200, 0.05f, 9);
  expect_matches_brute_force(c, 0.004f, 0.0095f);         // reach 3, dense
  expect_matches_brute_force(c, 0.004f, 0.0095f, 10);     // reach 3, sparse
}

TEST(Grid, ResultDoesNotDependOnThreadCount) {
  const auto p = apps::jittered_lattice(60000, 0.002f, 0.1f, 4, true);
  Cloud c{p.x, p.y, p.z};
  UniformGrid g1, g2;
  NeighborList n1, n2;
  GridSettings s{0.004f, 0, 1};
  ASSERT_TRUE(g1.build(c.x.data(), c.y.data(), c.z.data(), c.size(), s).ok());
  s.threads = 2;
  ASSERT_TRUE(g2.build(c.x.data(), c.y.data(), c.z.data(), c.size(), s).ok());
  n1.build(g1, 0.004f, 1);
  n2.build(g2, 0.004f, 2);
  ASSERT_TRUE(std::equal(g1.order().begin(), g1.order().end(), g2.order().begin(), g2.order().end()));
  ASSERT_TRUE(std::equal(n1.offsets().begin(), n1.offsets().end(), n2.offsets().begin(), n2.offsets().end()));
  ASSERT_TRUE(std::equal(n1.indices().begin(), n1.indices().end(), n2.indices().begin(), n2.indices().end()));
}

TEST(Grid, RejectsNonFiniteAndAbsurdInput) {
  Cloud c = random_cloud(10, 1.0f, 1);
  c.x[3] = std::numeric_limits<float>::quiet_NaN();
  UniformGrid g;
  Status s = g.build(c.x.data(), c.y.data(), c.z.data(), c.size(), {0.1f});
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("NaN"), std::string::npos) << s.message();
  c.x[3] = 3e30f;
  s = g.build(c.x.data(), c.y.data(), c.z.data(), c.size(), {0.1f});
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("out of range"), std::string::npos) << s.message();
  c.x[3] = 0.5f;
  EXPECT_FALSE(g.build(c.x.data(), c.y.data(), c.z.data(), c.size(), {0.0f}).ok());
  EXPECT_FALSE(g.build(c.x.data(), c.y.data(), c.z.data(), c.size(), {-1.0f}).ok());
  EXPECT_TRUE(g.build(c.x.data(), c.y.data(), c.z.data(), c.size(), {0.1f}).ok());
}

// The bounds pass runs eight lanes at a time with a scalar tail, on each thread's share: a NaN or
// an infinity in any coordinate at any place (first lane, last lane of a block, the tail) is an
// error naming it, and the bounds of finite input are exactly its minimum and maximum.
TEST(Grid, BoundsPassFindsEveryNonFiniteValueAndTheExactExtremes) {
  // 50,003: enough particles for the build to run on two threads, whose shares meet at 25,001.
  for (std::size_t n : {1u, 7u, 8u, 9u, 16u, 37u, 50003u}) {
    for (int threads : {1, 2}) {
      Cloud c = random_cloud(n, 0.05f, static_cast<unsigned>(n));
      UniformGrid g;
      GridSettings gs{0.004f, 0, threads};
      ASSERT_TRUE(g.build(c.x.data(), c.y.data(), c.z.data(), n, gs).ok());
      float lo[3], hi[3];
      const std::vector<float>* axes[3] = {&c.x, &c.y, &c.z};
      for (int a = 0; a < 3; ++a) {
        lo[a] = *std::min_element(axes[a]->begin(), axes[a]->end());
        hi[a] = *std::max_element(axes[a]->begin(), axes[a]->end());
        EXPECT_EQ(g.particle_bounds().lo[a], lo[a]) << n << " particles, axis " << a;
        EXPECT_EQ(g.particle_bounds().hi[a], hi[a]) << n << " particles, axis " << a;
      }
      for (std::size_t at : {std::size_t{0}, std::size_t{7}, std::size_t{8}, n / 2 - 1, n / 2, n / 2 + 1, n - 1})
        for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                          -std::numeric_limits<float>::infinity()})
          for (int a = 0; a < 3; ++a) {
            if (at >= n) continue;
            Cloud d = c;
            std::vector<float>* v[3] = {&d.x, &d.y, &d.z};
            (*v[a])[at] = bad;
            const Status st = g.build(d.x.data(), d.y.data(), d.z.data(), n, gs);
            EXPECT_FALSE(st.ok()) << n << " particles, " << bad << " at " << at << " axis " << a;
            EXPECT_NE(st.message().find("NaN or infinite"), std::string::npos) << st.message();
          }
    }
  }
}

TEST(Grid, CellQueriesMatchTheDefinition) {
  const Cloud c = random_cloud(3000, 0.04f, 21);
  for (std::uint64_t max_dense : {std::uint64_t{0}, std::uint64_t{10}}) {
    UniformGrid g;
    GridSettings s{0.004f, max_dense, 0};
    ASSERT_TRUE(g.build(c.x.data(), c.y.data(), c.z.data(), c.size(), s).ok());
    // Every particle is in the cell floor((x - origin) / h), and each cell's run holds exactly those.
    std::size_t covered = 0;
    for (const OccupiedCell& cell : g.occupied_cells()) {
      for (std::uint32_t k = cell.particles.begin; k < cell.particles.end; ++k) {
        const std::uint32_t i = g.order()[k];
        const Vec3f p(c.x[i], c.y[i], c.z[i]);
        EXPECT_EQ(g.cell_of(p), cell.coords);
        const Vec3f expect = ((p - g.origin()) * (1.0f / g.cell_size())).array().floor();
        EXPECT_EQ(expect.cast<int>(), cell.coords);
        EXPECT_EQ(g.sorted_x()[k], c.x[i]);
      }
      EXPECT_EQ(g.particles_of(cell.coords).begin, cell.particles.begin);
      covered += cell.particles.size();
    }
    EXPECT_EQ(covered, c.size());
    // Box query: exactly the occupied cells whose coordinates fall in the box's cell range.
    const Vec3f lo(0.011f, 0.0f, 0.02f), hi(0.027f, 0.015f, 0.05f);
    std::vector<Vec3i> got;
    g.for_each_cell_in_box(lo, hi, [&](const OccupiedCell& oc) { got.push_back(oc.coords); });
    const Vec3i a = g.cell_of(lo), b = g.cell_of(hi);
    std::size_t expected = 0;
    for (const OccupiedCell& oc : g.occupied_cells())
      expected += (oc.coords.array() >= a.array()).all() && (oc.coords.array() <= b.array()).all();
    EXPECT_EQ(got.size(), expected);
    EXPECT_GT(expected, 10u);
    for (const Vec3i& v : got) EXPECT_TRUE((v.array() >= a.array()).all() && (v.array() <= b.array()).all());
  }
}

// Every cell, row and neighbourhood query of a dense grid over c against particle counts by the
// definition; `few`: the case must take the build for few particles in a large box (a radix sort
// of the particles' cells, the cell starts filled run by run), else the counting sort over every
// cell. `prior`: a cloud the same grid is built over first, in the same frame, so that rows it
// occupies and c does not keep stale cell starts (only occupied rows' starts are written).
static void expect_dense_queries_match_the_definition(const Cloud& c, bool few, const Cloud* prior = nullptr,
                                                     int threads = 0) {
  UniformGrid g;
  const GridSettings gs{0.004f, 0, threads};
  if (prior) {
    ASSERT_TRUE(g.build(prior->x.data(), prior->y.data(), prior->z.data(), prior->size(), gs).ok());
    const Vec3i prior_dims = g.dims();
    ASSERT_TRUE(g.build(c.x.data(), c.y.data(), c.z.data(), c.size(), gs).ok());
    ASSERT_EQ(g.dims(), prior_dims) << "the prior cloud must span the same frame";
  } else {
    ASSERT_TRUE(g.build(c.x.data(), c.y.data(), c.z.data(), c.size(), gs).ok());
  }
  ASSERT_TRUE(g.dense());
  const Vec3i d = g.dims();
  if (few) ASSERT_GT(static_cast<std::size_t>(d.prod()), 4 * c.size());
  else ASSERT_LE(static_cast<std::size_t>(d.prod()), 4 * c.size());
  std::vector<std::uint32_t> count(static_cast<std::size_t>(d.prod()), 0);
  auto at = [&](int i, int j, int k) { return static_cast<std::size_t>(i + d.x() * (j + d.y() * k)); };
  for (std::size_t q = 0; q < c.size(); ++q) {
    const Vec3i cell = g.cell_of(Vec3f(c.x[q], c.y[q], c.z[q]));
    ++count[at(cell.x(), cell.y(), cell.z())];
  }
  std::size_t empty_rows = 0;
  for (int k = 0; k < d.z(); ++k)
    for (int j = 0; j < d.y(); ++j) {
      std::uint32_t row_total = 0;
      for (int i = 0; i < d.x(); ++i) {
        const ParticleRange r = g.particles_of(Vec3i(i, j, k));
        ASSERT_EQ(r.size(), count[at(i, j, k)]) << i << " " << j << " " << k;
        for (std::uint32_t p = r.begin; p < r.end; ++p)
          ASSERT_EQ(g.cell_of(Vec3f(g.sorted_x()[p], g.sorted_y()[p], g.sorted_z()[p])), Vec3i(i, j, k));
        row_total += count[at(i, j, k)];
      }
      empty_rows += row_total == 0;
      // The row's bit (the detector's skip of rows without particles).
      ASSERT_EQ((g.row_bits(k)[j >> 6] >> (j & 63)) & 1u, row_total > 0 ? 1u : 0u) << "row " << j << " " << k;
      // Every x-range of the row, ends beyond the grid (clamped) included.
      for (int i0 = -1; i0 <= d.x(); ++i0)
        for (int i1 = i0; i1 <= d.x(); ++i1) {
          std::uint32_t expect = 0;
          for (int i = std::max(i0, 0); i <= std::min(i1, d.x() - 1); ++i) expect += count[at(i, j, k)];
          ASSERT_EQ(g.row_has_particles(i0, i1, j, k), expect > 0) << i0 << ".." << i1 << " " << j << " " << k;
          std::uint32_t got = 0;
          g.for_each_run_in_row(i0, i1, j, k, [&](ParticleRange r) { got += r.size(); });
          ASSERT_EQ(got, expect);
        }
    }
  EXPECT_GT(empty_rows, static_cast<std::size_t>(d.y() * d.z()) / 2) << "the case must leave most rows empty";
  // No bit beyond the last row of a slice's last word.
  const int words = (d.y() + 63) / 64;
  for (int k = 0; k < d.z(); ++k)
    if (d.y() % 64 != 0) {
      ASSERT_EQ(g.row_bits(k)[words - 1] >> (d.y() % 64), 0u) << "slice " << k;
    }
  // The neighbour runs of every occupied cell hold exactly its 27-cell neighbourhood's particles.
  for (const OccupiedCell& oc : g.occupied_cells()) {
    std::uint32_t got = 0, expect = 0;
    g.for_each_neighbor_run(oc.coords, 1, [&](ParticleRange r) { got += r.size(); });
    for (int k = oc.coords.z() - 1; k <= oc.coords.z() + 1; ++k)
      for (int j = oc.coords.y() - 1; j <= oc.coords.y() + 1; ++j)
        for (int i = oc.coords.x() - 1; i <= oc.coords.x() + 1; ++i)
          if (i >= 0 && j >= 0 && k >= 0 && i < d.x() && j < d.y() && k < d.z()) expect += count[at(i, j, k)];
    ASSERT_EQ(got, expect);
  }
}

// Both dense builds (the counting sort over every cell; the radix sort of few particles in a large
// box, whose run-by-run fill of the cell starts no other grid test checked cell by cell). A pool, a
// stream above it and a lone particle in a far corner leave most rows empty, also between
// occupied ones; pools far apart in y need two words of row bits per slice.
TEST(Grid, BothDenseBuildsAnswerEveryRowAndCellQuery) {
  for (int pool : {300, 3000}) {
    SCOPED_TRACE("pool of " + std::to_string(pool));
    Cloud c;
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (int k = 0; k < pool; ++k) c.add(0.02f * u(rng), 0.02f * u(rng), 0.004f * u(rng));
    for (int k = 0; k < 60; ++k) c.add(0.01f + 0.002f * u(rng), 0.01f + 0.002f * u(rng), 0.01f + 0.1f * u(rng));
    c.add(0.039f, 0.0f, 0.13f);
    expect_dense_queries_match_the_definition(c, pool == 300);
    // The same grid built first over particles scattered through the whole frame (every few
    // rows occupied, with other starts), then over the pool and stream.
    Cloud prior = c;
    for (int k = 0; k < 400; ++k) prior.add(0.039f * u(rng), 0.02f * u(rng), 0.13f * u(rng));
    SCOPED_TRACE("rebuilt over a scattered cloud");
    expect_dense_queries_match_the_definition(c, pool == 300, &prior);
  }
  // More than 64 rows along y (two words of row bits per slice): pools at rows 0-5, 40-45, 70-75.
  Cloud c;
  std::mt19937 rng(6);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int k = 0; k < 3000; ++k) c.add(0.02f * u(rng), 0.14f * (k % 3) + 0.02f * u(rng), 0.02f * u(rng));
  ASSERT_NO_FATAL_FAILURE(expect_dense_queries_match_the_definition(c, false));
}

// Few particles in a large box, thousands of them (a pool, a stream and spray): the same order
// and cells for one, two and three threads, and every query as the definition says, also over a
// grid built first over another cloud in the same frame (its rows left with stale starts).
TEST(Grid, FewParticlesInALargeBoxGiveTheSameGridOnAnyThreadCount) {
  Cloud c;
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int k = 0; k < 4000; ++k) c.add(0.04f * u(rng), 0.03f * u(rng), 0.006f * u(rng));  // a pool
  for (int k = 0; k < 1000; ++k) c.add(0.01f + 0.003f * u(rng), 0.08f + 0.003f * u(rng), 0.2f * u(rng));  // a stream
  for (int k = 0; k < 200; ++k) c.add(0.04f * u(rng), 0.2f * u(rng), 0.2f * u(rng));  // spray
  c.add(0.0399f, 0.2f, 0.2f);
  std::vector<std::uint32_t> order;
  std::vector<OccupiedCell> cells;
  for (int threads : {1, 2, 3}) {
    SCOPED_TRACE(std::to_string(threads) + " threads");
    UniformGrid g;
    ASSERT_TRUE(g.build(c.x.data(), c.y.data(), c.z.data(), c.size(), GridSettings{0.004f, 0, threads}).ok());
    ASSERT_GT(static_cast<std::size_t>(g.dims().prod()), 4 * c.size()) << "the case must take the build for few particles";
    const std::vector<std::uint32_t> o(g.order().begin(), g.order().end());
    const std::vector<OccupiedCell> oc(g.occupied_cells().begin(), g.occupied_cells().end());
    if (threads == 1) {
      order = o, cells = oc;
    } else {
      ASSERT_EQ(o, order);
      ASSERT_EQ(oc.size(), cells.size());
      for (std::size_t q = 0; q < oc.size(); ++q) {
        ASSERT_EQ(oc[q].coords, cells[q].coords);
        ASSERT_EQ(oc[q].particles.begin, cells[q].particles.begin);
        ASSERT_EQ(oc[q].particles.end, cells[q].particles.end);
      }
    }
    ASSERT_NO_FATAL_FAILURE(expect_dense_queries_match_the_definition(c, true, nullptr, threads));
    Cloud prior = c;
    for (int k = 0; k < 3000; ++k) prior.add(0.04f * u(rng), 0.2f * u(rng), 0.2f * u(rng));
    ASSERT_NO_FATAL_FAILURE(expect_dense_queries_match_the_definition(c, true, &prior, threads));
  }
}

// The coarse block summary: for every box of cells, true when one of its cells holds a particle
// (never a false "empty"), false when no cell of the blocks it overlaps does (it is no coarser
// than its blocks). Both dense build paths (counting sort over the cells; the radix sort of few
// particles in a large box) and the sparse mode, where it always answers true.
TEST(Grid, BlockSummaryNeverMissesAnOccupiedCellAndIsNoCoarserThanItsBlocks) {
  Cloud c = random_cloud(1500, 0.03f, 5);
  // Fewer particles in the same frame (its corners fixed): the same grid object rebuilt on them
  // reuses its block table, which must not keep the last cloud's blocks.
  Cloud few = random_cloud(8, 0.03f, 8);
  few.add(0.0f, 0.0f, 0.0f);
  few.add(0.0299f, 0.0299f, 0.0299f);
  Cloud sparse_cloud = random_cloud(300, 0.03f, 6);
  sparse_cloud.add(0.4f, 0.4f, 0.4f);  // far away: ~10^6 cells for ~300 particles (radix path)
  UniformGrid g;
  Vec3i last_dims = Vec3i::Zero();
  bool same_dims_rebuilt = false;
  for (const Cloud* cloud : {&c, &few, &sparse_cloud})
    for (std::uint64_t max_dense : {std::uint64_t{0}, std::uint64_t{10}}) {
      GridSettings s{0.004f, max_dense, 1};
      ASSERT_TRUE(g.build(cloud->x.data(), cloud->y.data(), cloud->z.data(), cloud->size(), s).ok());
      const Vec3i dims = g.dims();
      same_dims_rebuilt |= cloud == &few && g.dense() && dims == last_dims;
      if (g.dense()) last_dims = dims;
      auto occupied = [&](const Vec3i& a, const Vec3i& b) {
        for (const OccupiedCell& oc : g.occupied_cells())
          if ((oc.coords.array() >= a.array()).all() && (oc.coords.array() <= b.array()).all()) return true;
        return false;
      };
      std::mt19937 rng(17);
      std::size_t empty_boxes = 0;
      for (int q = 0; q < 800; ++q) {
        Vec3i a, b;
        // Small boxes, and (every other one) boxes of up to 10 cells a side over many blocks.
        const int span = q % 2 ? 9 : 2;
        for (int ax = 0; ax < 3; ++ax) {
          const int lim = std::min(dims[ax], 12);  // the corner of a sparse cloud's huge box holds its particles
          a[ax] = std::uniform_int_distribution<int>(0, lim - 1)(rng);
          b[ax] = std::min(dims[ax] - 1, a[ax] + std::uniform_int_distribution<int>(0, span)(rng));
        }
        const bool any = g.blocks_hold_particles(a, b);
        if (occupied(a, b)) {
          EXPECT_TRUE(any) << "cells " << a.transpose() << " .. " << b.transpose();
        }
        if (!g.dense()) {
          EXPECT_TRUE(any);
          continue;
        }
        const int B = UniformGrid::kBlockCells;
        const Vec3i ba = (a.array() / B * B).matrix(), bb = ((b.array() / B + 1) * B - 1).matrix();
        const bool block_occupied = occupied(ba, bb);
        EXPECT_EQ(any, block_occupied) << "cells " << a.transpose() << " .. " << b.transpose();
        empty_boxes += !block_occupied;
      }
      if (g.dense() && cloud != &c) {
        EXPECT_GT(empty_boxes, 50u);  // the test saw empty space
      }
    }
  EXPECT_TRUE(same_dims_rebuilt) << "the test rebuilt no grid of the same dims";
}

// One neighbour list rebuilt on clouds of changing sizes (its arrays keep their storage between
// builds) equals brute force every time.
TEST(Grid, RebuiltNeighbourListsEqualBruteForce) {
  UniformGrid g;
  NeighborList nl;
  std::uint32_t seed = 20;
  for (std::size_t n : {3000u, 400u, 2000u, 0u, 1200u}) {
    const Cloud c = random_cloud(n, 0.04f, ++seed);
    GridSettings s;
    s.cell_size = 0.004f;
    ASSERT_TRUE(g.build(c.x.data(), c.y.data(), c.z.data(), c.size(), s).ok());
    nl.build(g, 0.004f, 2);
    std::vector<std::vector<std::uint32_t>> brute;
    brute_force_neighbors(c.x.data(), c.y.data(), c.z.data(), c.size(), 0.004f, brute);
    ASSERT_EQ(nl.offsets().size(), n + 1);
    ASSERT_EQ(nl.indices().size(), nl.offsets()[n]);
    for (std::uint32_t s2 = 0; s2 < n; ++s2) {
      std::vector<std::uint32_t> got;
      for (std::uint32_t t : nl.of(s2)) got.push_back(g.order()[t]);
      std::sort(got.begin(), got.end());
      ASSERT_EQ(got, brute[g.order()[s2]]) << n << " particles, particle " << g.order()[s2];
    }
  }
}

// A lattice origin: a multiple of the cell size at or below the minimum (within one cell), dims
// that still cover every particle, the same neighbours, and the same frame for a cloud that moved
// within its cells. Coordinates too large for a float to hold the lattice point keep the minimum.
TEST(Grid, LatticeOriginIsAMultipleOfTheCellBelowTheMinimum) {
  const float h = 0.004f;
  for (float shift : {0.0f, -0.0371f, 1.2345f, -3.0f * h}) {
    Cloud c = random_cloud(2000, 0.05f, 9);
    for (auto* v : {&c.x, &c.y, &c.z})
      for (float& q : *v) q += shift;
    UniformGrid g;
    GridSettings s;
    s.cell_size = h;
    s.lattice_origin = true;
    ASSERT_TRUE(g.build(c.x.data(), c.y.data(), c.z.data(), c.size(), s).ok());
    const Aabb& b = g.particle_bounds();
    // The frame snaps to blocks of kFrameSnap cells: the origin is the largest such multiple at
    // or below the minimum, and the far end the smallest beyond the maximum.
    const float block = UniformGrid::kFrameSnap * h;
    for (int a = 0; a < 3; ++a) {
      EXPECT_LE(g.origin()[a], b.lo[a]);
      EXPECT_GT(g.origin()[a], b.lo[a] - 1.0001f * block);
      const double q = static_cast<double>(g.origin()[a]) / block;
      EXPECT_NEAR(q, std::round(q), 1e-3) << "axis " << a << ", shift " << shift;
      EXPECT_EQ(g.dims()[a] % UniformGrid::kFrameSnap, 0) << "axis " << a;
      const float end = g.origin()[a] + g.dims()[a] * h;
      EXPECT_GT(end, b.hi[a]);
      EXPECT_LE(end, b.hi[a] + 1.0001f * block);
    }
    for (std::size_t i = 0; i < c.size(); ++i) {
      const Vec3i cell = g.cell_of(Vec3f(c.x[i], c.y[i], c.z[i]));
      ASSERT_TRUE((cell.array() >= 0).all() && (cell.array() < g.dims().array()).all()) << "particle " << i;
    }
    std::vector<std::vector<std::uint32_t>> brute;
    brute_force_neighbors(c.x.data(), c.y.data(), c.z.data(), c.size(), h, brute);
    EXPECT_EQ(grid_neighbors(c, h, h, 0, 0, nullptr, true), brute);
  }
  // Particles moved within their cells (away from the box faces): same origin and dims.
  Cloud c = random_cloud(500, 0.05f, 4), c2 = c;
  for (std::size_t i = 0; i < c.size(); ++i) c2.x[i] = 0.025f + 0.9f * (c.x[i] - 0.025f);
  c2.add(c.x[0], c.y[0], c.z[0]);
  UniformGrid g1, g2;
  GridSettings s{h, 0, 0, true};
  const auto xmin = std::min_element(c.x.begin(), c.x.end()), xmax = std::max_element(c.x.begin(), c.x.end());
  c2.add(*xmin, c.y[0], c.z[0]);
  c2.add(*xmax, c.y[0], c.z[0]);
  ASSERT_TRUE(g1.build(c.x.data(), c.y.data(), c.z.data(), c.size(), s).ok());
  ASSERT_TRUE(g2.build(c2.x.data(), c2.y.data(), c2.z.data(), c2.size(), s).ok());
  EXPECT_EQ(g1.origin(), g2.origin());
  EXPECT_EQ(g1.dims(), g2.dims());
  // Far from zero (beyond 2^22 cells): the minimum itself.
  Cloud far = random_cloud(100, 0.05f, 2);
  for (float& q : far.x) q += 3.0e4f;
  UniformGrid gf;
  ASSERT_TRUE(gf.build(far.x.data(), far.y.data(), far.z.data(), far.size(), s).ok());
  EXPECT_EQ(gf.origin().x(), *std::min_element(far.x.begin(), far.x.end()));
}
