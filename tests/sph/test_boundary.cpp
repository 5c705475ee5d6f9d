// Tissue boundary samples (Akinci et al. 2012): sampling, volumes, fluid-boundary neighbours
// found through the fluid's grid, caching and resampling after a cut.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <initializer_list>
#include <iostream>
#include <random>
#include <span>

#include "hemo/boundary.hpp"
#include "hemo/sph.hpp"
#include "validation.hpp"
#include "workloads.hpp"

using namespace hemo;

namespace {

struct Bound {
  UniformGrid grid;
  BoundarySamples samples;
  BoundaryStats stats;
};

// Grid over the given points.
void build_grid(UniformGrid& g, const std::vector<Vec3f>& pts, const GridSettings& gs) {
  std::vector<float> x, y, z;
  for (const Vec3f& p : pts) x.push_back(p.x()), y.push_back(p.y()), z.push_back(p.z());
  ASSERT_TRUE(g.build(x.data(), y.data(), z.data(), pts.size(), gs).ok());
}

// Grid over the given points (cell = h) and the samples bound to it.
void bind_samples(const std::vector<Vec3f>& pts, const TissueSurface& surface, float spacing, float h, Bound& b,
                  int threads = 0, float kernel_support = 0.0f) {
  GridSettings gs;
  gs.cell_size = h;
  ASSERT_NO_FATAL_FAILURE(build_grid(b.grid, pts, gs));
  b.samples.place(surface, spacing, 0.001f);
  b.stats = {};
  ASSERT_TRUE(b.samples.bind(b.grid, CubicSplineKernel(kernel_support > 0.0f ? kernel_support : h), threads, b.stats).ok());
}

// One of the project's meshes (m) as a tissue surface.
void load_surface(const char* file, SurfaceMesh& mesh, TissueSurface& surface) {
  ASSERT_TRUE(apps::load_data_mesh(file, mesh).ok()) << file;
  ASSERT_TRUE(surface.set_mesh(mesh).ok());
}

// count points uniformly at random in the bounding box of `vertices`.
std::vector<Vec3f> random_points_in_box(std::span<const Vec3f> vertices, int count, unsigned seed) {
  Aabb box;
  for (const Vec3f& v : vertices) box.extend(v);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> unit(0, 1);
  std::vector<Vec3f> pts;
  for (int i = 0; i < count; ++i) {
    const Vec3f u(unit(rng), unit(rng), unit(rng));
    pts.push_back(box.lo + u.cwiseProduct(box.hi - box.lo));
  }
  return pts;
}

// Points near a surface: every stride-th vertex pushed off by up to `spread` along each axis.
std::vector<Vec3f> points_near_vertices(std::span<const Vec3f> vertices, std::size_t stride, float spread,
                                        unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<Vec3f> pts;
  for (std::size_t v = 0; v < vertices.size(); v += stride) pts.push_back(vertices[v] + spread * Vec3f(u(rng), u(rng), u(rng)));
  return pts;
}

// Sorted particle s's boundary neighbours as (position, volume), sorted.
std::vector<std::array<float, 4>> listed_samples(const BoundarySamples& b, std::uint32_t s) {
  std::vector<std::array<float, 4>> out;
  for (std::uint32_t k = b.offsets()[s]; k < b.offsets()[s + 1]; ++k) {
    const std::uint32_t q = b.indices()[k];
    out.push_back({b.x()[q], b.y()[q], b.z()[q], b.volume()[q]});
  }
  std::sort(out.begin(), out.end());
  return out;
}

// Two bindings list the same samples for a particle: the same positions, and volumes equal to
// rounding (summed in another binned order). A missing or stale neighbour sample would change a
// volume by percents. Returns how many were compared.
std::size_t expect_same_samples(const std::vector<std::array<float, 4>>& a, const std::vector<std::array<float, 4>>& b,
                                std::uint32_t particle) {
  EXPECT_EQ(a.size(), b.size()) << "particle " << particle;
  if (a.size() != b.size()) return 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k][0], b[k][0]);
    EXPECT_EQ(a[k][1], b[k][1]);
    EXPECT_EQ(a[k][2], b[k][2]);
    EXPECT_NEAR(a[k][3], b[k][3], 1e-5f * b[k][3]) << "volume of a sample of particle " << particle;
  }
  return a.size();
}

float boundary_density(const Bound& b, std::uint32_t s, const Vec3f& p, float h) {
  const CubicSplineKernel W(h);
  float sum = 0.0f;
  for (std::uint32_t k = b.samples.offsets()[s]; k < b.samples.offsets()[s + 1]; ++k) {
    const std::uint32_t q = b.samples.indices()[k];
    sum += b.samples.volume()[q] * W.value((Vec3f(b.samples.x()[q], b.samples.y()[q], b.samples.z()[q]) - p).norm());
  }
  return sum;
}

// The samples of `surface` bound to a grid over pts: at spacing `bad` refused with a message
// holding every one of `parts` and no sample placed, then at `good` bound. Returns the samples
// placed at `good` (0 after a failed expectation).
/// The grid of `pts` (cells of 4 mm) and the surface's samples at `spacing`, bound to it.
Status bind_at(const TissueSurface& surface, const std::vector<Vec3f>& pts, float spacing, Bound& b) {
  GridSettings gs;
  gs.cell_size = 0.004f;
  build_grid(b.grid, pts, gs);
  b.samples.place(surface, spacing, 0.001f);
  return b.samples.bind(b.grid, CubicSplineKernel(0.004f), 0, b.stats);
}

std::size_t expect_refused_then_bound(const TissueSurface& surface, const std::vector<Vec3f>& pts, float bad, float good,
                                      std::initializer_list<const char*> parts, Bound& b) {
  const Status e = bind_at(surface, pts, bad, b);
  EXPECT_FALSE(e.ok());
  for (const char* part : parts) EXPECT_NE(e.message().find(part), std::string::npos) << e.message();
  EXPECT_EQ(b.samples.sample_count(), 0u);
  b.samples.place(surface, good, 0.001f);
  b.stats = {};
  const Status ok = b.samples.bind(b.grid, CubicSplineKernel(0.004f), 0, b.stats);
  EXPECT_TRUE(ok.ok()) << ok.message();
  return ok.ok() ? b.samples.sample_count() : 0;
}

}  // namespace

// A sample spacing far below the triangles' size (microns on a box of centimetre tiles, ~1e9
// samples) is refused with a message before anything is placed, and the same surface at a sane
// spacing binds again afterwards.
TEST(Boundary, ASpacingThatNeedsTooManySamplesIsRefusedWithAMessage) {
  TissueSurface box;
  ASSERT_TRUE(box.set_mesh(apps::open_box(Vec3f(0, 0, 0), Vec3f(0.4f, 0.4f, 0.2f), 0.02f)).ok());
  const std::vector<Vec3f> pts = {Vec3f(0.2f, 0.2f, 0.002f), Vec3f(0.21f, 0.2f, 0.002f)};
  Bound b;
  EXPECT_GT(expect_refused_then_bound(box, pts, 2e-6f, 0.002f, {"samples; at most 20000000"}, b), 0u);
  EXPECT_GT(b.samples.indices().size(), 0u);  // the particles on the floor list samples
}

TEST(Boundary, PlaneGivesTheOneLayerDensityOfAkinci) {
  // Particles d/2 and d above a wide floor: the normalised one-layer sum, computed independently
  // on an ideal square lattice of samples (same kernel), is 0.695 and 0.214. Averaged over
  // positions across the floor: the centroid lattice of our sampler is not square.
  const float d = 0.002f, h = 2 * d;
  TissueSurface floor;
  ASSERT_TRUE(floor.set_mesh(apps::open_box(Vec3f(-0.03f, -0.03f, 0), Vec3f(0.03f, 0.03f, 0.03f))).ok());
  for (auto [height, expected] : {std::pair{0.5f, 0.695f}, std::pair{1.0f, 0.214f}}) {
    std::vector<Vec3f> pts;
    for (int i = 0; i < 10; ++i)
      for (int j = 0; j < 10; ++j) pts.emplace_back(-0.01f + 0.00037f * i, -0.01f + 0.00041f * j, height * d);
    Bound b;
    bind_samples(pts, floor, d, h, b);
    double mean = 0.0;
    for (std::uint32_t s = 0; s < pts.size(); ++s) mean += boundary_density(b, s, pts[b.grid.order()[s]], h);
    mean /= pts.size();
    std::cout << "[ plane ] height " << height << " d: mean boundary density " << mean << " (lattice " << expected << ")\n";
    EXPECT_NEAR(mean, expected, 0.03f) << "height " << height << " d";
  }
}

// A floor triangulated as a fan of slivers from one corner (as a host's cut can cap an opening,
// and as the scene tool's own caps were: 6-8 cm long, a millimetre or less wide) is sampled by its
// area, not by its slivers' lengths: the n^2 subdivision that the slivers' length asks for would
// place ~10x the samples, packed across each sliver (the liver cut's fan caps: 47,000 samples where
// their area needs 5,000, and a boundary phase 4x slower after the cut). The particles above it
// must still see the plane's one-layer density.
TEST(Boundary, AFanOfSliversIsSampledByItsAreaAndGivesThePlanesDensity) {
  const float d = 0.002f, h = 2 * d, a = 0.03f;
  SurfaceMesh fan;
  fan.vertices.emplace_back(-a, -a, 0.0f);  // the apex
  for (int i = 0; i <= 60; ++i) fan.vertices.emplace_back(-a + i * 0.001f, a, 0.0f);       // the far edge y = a
  for (int i = 1; i <= 60; ++i) fan.vertices.emplace_back(a, a - i * 0.001f, 0.0f);        // then x = a, downwards
  for (std::uint32_t v = 1; v + 1 < fan.vertices.size(); ++v) fan.triangles.push_back({0, v + 1, v});  // facing +z
  TissueSurface surface;
  ASSERT_TRUE(surface.set_mesh(fan).ok());
  ASSERT_EQ(surface.degenerate_count(), 0u);
  // What each sliver needs: a column of samples every spacing along it (each is under a spacing
  // wide), and what the subdivision's rule (n = ceil(max(sqrt(area), length / 2) / spacing)) gives.
  std::size_t columns = 0, subdivision = 0;
  for (const Triangle& f : fan.triangles) {
    const Vec3f &p0 = fan.vertices[f[0]], &p1 = fan.vertices[f[1]], &p2 = fan.vertices[f[2]];
    const float longest = std::max({(p1 - p0).norm(), (p2 - p1).norm(), (p0 - p2).norm()});
    const float area = 0.5f * (p1 - p0).cross(p2 - p0).norm();
    columns += static_cast<std::size_t>(std::ceil(longest / d));
    const auto n = static_cast<std::size_t>(std::ceil(std::max(std::sqrt(area), 0.5f * longest) / d));
    subdivision += n * n;
  }
  std::vector<Vec3f> pts;
  for (int i = 0; i < 12; ++i)
    for (int j = 0; j < 12; ++j) pts.emplace_back(-0.022f + 0.0037f * i, -0.022f + 0.0039f * j, 0.0f);
  for (auto [height, expected] : {std::pair{0.5f, 0.695f}, std::pair{1.0f, 0.214f}}) {
    std::vector<Vec3f> at = pts;
    for (Vec3f& p : at) p.z() = height * d;
    Bound b;
    bind_samples(at, surface, d, h, b);
    EXPECT_GE(b.stats.samples, columns) << "a sample at least every spacing along each sliver";
    EXPECT_LE(b.stats.samples, columns + columns / 4) << "and hardly more: one across, each sliver is thinner than a spacing";
    EXPECT_GT(subdivision, 8 * b.stats.samples) << "the subdivision would have placed many more";
    for (std::uint32_t q = 0; q < b.samples.binned_count(); ++q) {
      const Vec3f w = b.samples.weights_of(q);
      ASSERT_TRUE(w.minCoeff() >= 0.0f && std::fabs(w.sum() - 1.0f) < 1e-5f) << "inside its triangle: " << w.transpose();
    }
    double mean = 0.0, lo = 1e30, hi = 0.0;
    for (std::uint32_t s = 0; s < at.size(); ++s) {
      const double rho = boundary_density(b, s, at[b.grid.order()[s]], h);
      mean += rho / at.size(), lo = std::min(lo, rho), hi = std::max(hi, rho);
    }
    std::cout << "[ fan ] " << fan.triangles.size() << " slivers, " << b.stats.samples << " samples (subdivision "
              << subdivision << "); height " << height << " d: boundary density " << mean << " (" << lo << " .. " << hi
              << "; lattice " << expected << ")\n";
    EXPECT_NEAR(mean, expected, 0.03f) << "height " << height << " d";
    EXPECT_LT((hi - lo) / mean, 0.15) << "smooth across the fan";
  }
}

TEST(Boundary, AWallOneRadiusAwayGivesTheDensityOfTheFluidHalfSpaceItReplaces) {
  // The short boundary model (boundary.hpp): samples at its default spacing, kernel of support
  // h / 2, strength s. A particle one radius above a wide floor, anywhere across it, must get
  // from the samples the density that the fluid half-space below the floor would give: summed
  // here independently, over a fine lattice of fluid volume elements.
  const float r = 0.001f, d = 2 * r, h = 2 * d;
  const CubicSplineKernel W(h), Wb(boundary_kernel_support(h));
  const float strength = boundary_strength(W, Wb, r);
  double missing = 0.0;
  const int n = 40;  // elements per h
  const double e = h / n;
  for (int i = -n; i < n; ++i)
    for (int j = -n; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        const Vec3d q((i + 0.5) * e, (j + 0.5) * e, -(k + 0.5) * e);
        missing += W.value(static_cast<float>((q - Vec3d(0, 0, r)).norm())) * e * e * e;
      }
  EXPECT_GT(strength, 0.5f) << "order one: a sample stands for fluid of about its own volume";
  EXPECT_LT(strength, 1.5f);
  FluidSettings f;
  f.boundary_model = BoundaryModel::Short;
  // The floor of an open box [lo, hi], two triangles; particles one radius above it, spread over
  // a patch at `from` with steps (dx, dy).
  auto check_floor = [&](const char* name, const Vec3f& lo, const Vec3f& hi, const Vec3f& from, float dx, float dy) {
    TissueSurface floor;
    ASSERT_TRUE(floor.set_mesh(apps::open_box(lo, hi)).ok());
    std::vector<Vec3f> pts;
    for (int i = 0; i < 10; ++i)
      for (int j = 0; j < 10; ++j) pts.emplace_back(from.x() + dx * i, from.y() + dy * j, r);
    Bound b;
    bind_samples(pts, floor, f.effective_boundary_spacing(), h, b, 0, Wb.support());
    double lo_sum = 1e30, hi_sum = 0.0, mean = 0.0;
    for (std::uint32_t q = 0; q < pts.size(); ++q) {
      double sum = 0.0;
      const Vec3f p = pts[b.grid.order()[q]];
      for (std::uint32_t k = b.samples.offsets()[q]; k < b.samples.offsets()[q + 1]; ++k) {
        const std::uint32_t t = b.samples.indices()[k];
        sum += strength * b.samples.volume()[t] * Wb.value((Vec3f(b.samples.x()[t], b.samples.y()[t], b.samples.z()[t]) - p).norm());
      }
      lo_sum = std::min(lo_sum, sum), hi_sum = std::max(hi_sum, sum), mean += sum / pts.size();
    }
    std::cout << "[ wall ] " << name << ": strength " << strength << ", missing half-space density " << missing
              << ", wall " << mean << " (" << lo_sum << " .. " << hi_sum << ")\n";
    EXPECT_NEAR(mean / missing, 1.0, 0.02) << name << ": the wall stands for the missing fluid";
    EXPECT_LT((hi_sum - lo_sum) / mean, 0.03) << name << ": and is smooth along the wall (samples dense enough for its kernel)";
  };
  check_floor("6 cm square floor", Vec3f(-0.03f, -0.03f, 0), Vec3f(0.03f, 0.03f, 0.03f), Vec3f(-0.01f, -0.01f, 0), 0.00037f, 0.00041f);
  // A long, narrow floor (a dam break's tank): its two triangles' diagonals need ~1,500 samples
  // along them. Sampled at most 256 along an edge (until the twenty-eighth session), its samples
  // stood 2.3 mm apart along it, beyond the kernel's support (2 mm), and the wall had holes.
  check_floor("60 cm x 8 mm floor", Vec3f(-0.3f, 0, 0), Vec3f(0.3f, 0.008f, 0.01f), Vec3f(-0.1f, 0.0035f, 0), 0.00213f, 0.0001f);
}

// A triangle that needs more samples along an edge than the sampler places (65,536) is refused
// with a message naming it, instead of being sampled more thinly than the spacing asks.
TEST(Boundary, ATriangleTooLongForItsSpacingIsRefusedNotThinned) {
  SurfaceMesh strip;
  strip.vertices = {Vec3f(0, 0, 0), Vec3f(40.0f, 0, 0), Vec3f(0, 0.001f, 0)};  // 40 m at 0.4 mm: 100,000 along
  strip.triangles = {{0, 1, 2}};
  TissueSurface surface;
  ASSERT_TRUE(surface.set_mesh(strip).ok());
  const std::vector<Vec3f> pts = {Vec3f(1.0f, 0.0005f, 0.001f), Vec3f(1.001f, 0.0005f, 0.001f)};
  Bound b;
  // At 1 mm it asks for fewer than the bound along it (40,000) and is sampled.
  EXPECT_GE(expect_refused_then_bound(surface, pts, 0.0004f, 0.001f,
                                      {"need more than 65536 samples along an edge", "triangle 0: longest edge 40"}, b),
            40000u);
  // An edge of 1.4e20 m (a float squared length of infinity) is named by its length.
  SurfaceMesh huge;
  huge.vertices = {Vec3f(0, 0, 0), Vec3f(1e20f, 0, 0), Vec3f(0, 1e20f, 0)};
  huge.triangles = {{0, 1, 2}};
  TissueSurface far;
  ASSERT_TRUE(far.set_mesh(huge).ok());
  Bound c;
  const Status e = bind_at(far, pts, 0.001f, c);
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.message().find("triangle 0: longest edge 1.41421e+20 m"), std::string::npos) << e.message();
}

TEST(Boundary, ModelsAreNamedAndSetTheirKernelStrengthAndSpacing) {
  FluidSettings f;
  BoundaryModel m = BoundaryModel::Akinci;
  ASSERT_TRUE(parse_boundary_model("short", m));
  EXPECT_EQ(m, BoundaryModel::Short);
  EXPECT_EQ(boundary_model_name(m), "short");
  EXPECT_FALSE(parse_boundary_model("mirror", m));
  EXPECT_EQ(f.boundary_model, BoundaryModel::Akinci) << "the default stays the cheaper model";
  EXPECT_FLOAT_EQ(f.effective_boundary_spacing(), f.spacing());
  const DfsphSolver akinci(f);
  EXPECT_EQ(akinci.boundary_kernel().support(), akinci.kernel().support());
  EXPECT_EQ(akinci.boundary_strength(), 1.0f);
  f.boundary_model = BoundaryModel::Short;
  EXPECT_FLOAT_EQ(f.effective_boundary_spacing(), 0.4f * f.spacing());
  f.boundary_spacing = 0.0015f;
  EXPECT_FLOAT_EQ(f.effective_boundary_spacing(), 0.0015f) << "an explicit spacing wins";
  const DfsphSolver short_model(f);
  EXPECT_FLOAT_EQ(short_model.boundary_kernel().support(), 0.5f * short_model.kernel().support());
  EXPECT_FLOAT_EQ(short_model.boundary_strength(),
                  boundary_strength(short_model.kernel(), short_model.boundary_kernel(), f.particle_radius));
  f.boundary_model = static_cast<BoundaryModel>(7);
  EXPECT_NE(f.validate().message().find("boundary_model"), std::string::npos);
}

TEST(Boundary, NeighboursThroughTheFluidGridEqualBruteForce) {
  const float d = 0.002f, h = 2 * d;
  SurfaceMesh mesh;
  TissueSurface liver;
  ASSERT_NO_FATAL_FAILURE(load_surface("liver_openhelp_2052.stl", mesh, liver));
  const std::vector<Vec3f> pts = random_points_in_box(mesh.vertices, 3000, 7);
  Bound b;
  bind_samples(pts, liver, d, h, b);
  ASSERT_GT(b.stats.samples, 1000u);
  ASSERT_GT(b.stats.active, 100u);
  std::size_t pairs = 0;
  for (std::uint32_t s = 0; s < pts.size(); ++s) {
    const Vec3f p = pts[b.grid.order()[s]];
    std::vector<Vec3f> got;
    for (std::uint32_t k = b.samples.offsets()[s]; k < b.samples.offsets()[s + 1]; ++k) {
      const std::uint32_t q = b.samples.indices()[k];
      got.emplace_back(b.samples.x()[q], b.samples.y()[q], b.samples.z()[q]);
      EXPECT_GT(b.samples.volume()[q], 0.0f);
      EXPECT_LT((got.back() - p).norm(), h);
    }
    // Every binned sample within h of p appears (binning keeps all samples within 2h of the grid).
    std::size_t within = 0;
    for (std::size_t q = 0; q < b.samples.binned_count(); ++q)
      if ((Vec3f(b.samples.x()[q], b.samples.y()[q], b.samples.z()[q]) - p).squaredNorm() < h * h) ++within;
    EXPECT_EQ(got.size(), within) << "particle " << s;
    pairs += got.size();
  }
  EXPECT_GT(pairs, 1000u);
  // Every listed sample's volume is Akinci's 1 / sum_k W(x_b - x_k) over all binned samples
  // (brute force, double precision, scalar kernel): to float rounding.
  const CubicSplineKernel W(h);
  std::vector<std::uint8_t> listed(b.samples.binned_count(), 0);
  for (std::uint32_t q : b.samples.indices()) listed[q] = 1;
  std::size_t checked = 0;
  for (std::size_t q = 0; q < listed.size(); ++q) {
    if (!listed[q]) continue;
    const Vec3f pq(b.samples.x()[q], b.samples.y()[q], b.samples.z()[q]);
    double sum = 0.0;
    for (std::size_t k = 0; k < b.samples.binned_count(); ++k)
      sum += W.value((Vec3f(b.samples.x()[k], b.samples.y()[k], b.samples.z()[k]) - pq).norm());
    ASSERT_NEAR(b.samples.volume()[q], 1.0 / sum, 1e-5 / sum) << "sample " << q;
    ++checked;
  }
  EXPECT_GT(checked, 100u);
}

// Binning skips the triangles far from the fluid (coarse blocks of the fluid's grid). A few
// particles scattered over the liver must get the same boundary neighbours with the same volumes
// as when a dense cloud fills the liver's box and nothing is skipped: no sample that a particle or
// a neighbouring sample's volume needs was left out.
TEST(Boundary, SkippingFarTrianglesLosesNoNeighbourAndNoVolume) {
  const float d = 0.002f, h = 2 * d;
  SurfaceMesh mesh;
  TissueSurface liver;
  ASSERT_NO_FATAL_FAILURE(load_surface("liver_openhelp_13070.stl", mesh, liver));
  // A moving surface (a still one bins every sample of the frame, to reuse the binning).
  std::vector<Vec3f> moved = mesh.vertices;
  for (Vec3f& v : moved) v.z() += 1e-5f;
  ASSERT_TRUE(liver.set_positions(moved).ok());
  // Particles near the surface: vertices pushed off by up to h along a random direction.
  const std::vector<Vec3f> few = points_near_vertices(mesh.vertices, 97, 0.6f * h, 11);
  std::vector<Vec3f> all = few;
  for (const Vec3f& p : random_points_in_box(mesh.vertices, 40000, 3)) all.push_back(p);
  Bound sparse, dense;
  bind_samples(few, liver, d, h, sparse);
  bind_samples(all, liver, d, h, dense);
  ASSERT_LT(sparse.stats.binned, dense.stats.binned / 2) << "the sparse fluid should skip most triangles";
  // Per particle of `few`: its samples in both bindings.
  auto samples_of = [](const Bound& b, std::uint32_t particle) {
    std::uint32_t s = 0;
    while (b.grid.order()[s] != particle) ++s;
    return listed_samples(b.samples, s);
  };
  std::size_t pairs = 0;
  for (std::uint32_t i = 0; i < few.size(); ++i)
    pairs += expect_same_samples(samples_of(sparse, i), samples_of(dense, i), i);
  EXPECT_GT(pairs, 500u);
}

// Lists widened along each particle's path (BoundaryReach, PBF): particle s lists exactly the
// samples within h + extra[s] of its position shifted by shift[s], on a still liver (every sample
// of the frame binned) and on a moving one (the samples near the fluid binned: they must include
// the widened lists' and their volumes' neighbours), against brute force over the samples a dense
// cloud filling the liver's box binds; each listed sample's volume as that binding's. Random
// shifts and extras up to |shift| + extra = h, from none (the plain lists) up.
TEST(Boundary, ListsWidenedAlongEachParticlesPathHoldExactlyTheSamplesOfItsSphere) {
  const float d = 0.002f, h = 2 * d;
  SurfaceMesh mesh;
  TissueSurface liver;
  ASSERT_NO_FATAL_FAILURE(load_surface("liver_openhelp_2052.stl", mesh, liver));
  for (bool moving : {false, true}) {
    if (moving) {
      std::vector<Vec3f> moved = mesh.vertices;
      for (Vec3f& v : moved) v.z() += 1e-5f;
      ASSERT_TRUE(liver.set_positions(moved).ok());
    }
    // Particles near the vertices in the middle of the liver's length only: its samples beyond
    // the grid's frame are then many (a widened list reaches two cells past it, and those
    // samples' volumes a third).
    Aabb box;
    for (const Vec3f& v : mesh.vertices) box.extend(v);
    std::vector<Vec3f> few;
    for (const Vec3f& p : points_near_vertices(mesh.vertices, 5, 1.5f * h, 5))
      if (std::abs(p.x() - 0.5f * (box.lo.x() + box.hi.x())) < 0.2f * (box.hi.x() - box.lo.x())) few.push_back(p);
    std::vector<Vec3f> all = few;
    for (const Vec3f& p : random_points_in_box(mesh.vertices, 20000, 9)) all.push_back(p);
    Bound wide, dense;
    bind_samples(all, liver, d, h, dense);
    GridSettings gs;
    gs.cell_size = h;
    ASSERT_NO_FATAL_FAILURE(build_grid(wide.grid, few, gs));
    // Shifts and extras per sorted particle: every fourth none, the others random.
    std::mt19937 rng(17);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::vector<float> shift(3 * few.size()), extra(few.size());
    for (std::size_t s = 0; s < few.size(); ++s) {
      if (s % 4 == 0) continue;
      const Vec3f dir = Vec3f(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f).normalized();
      const float len = h * u(rng), e = (h - len) * (s % 2 ? 0.999f : u(rng));  // half of them reaching ~2 h
      for (int a = 0; a < 3; ++a) shift[3 * s + a] = len * dir[a];
      extra[s] = e;
    }
    wide.samples.place(liver, d, 0.001f);
    ASSERT_TRUE(wide.samples.bind(wide.grid, CubicSplineKernel(h), 0, wide.stats, {shift.data(), extra.data(), h}).ok());
    // Akinci's volume 1 / sum_k W(x_b - x_k) over all the dense binding's samples (brute force).
    const CubicSplineKernel W(h);
    auto volume_at = [&](const Vec3f& x) {
      double sum = 0.0;
      for (std::size_t k = 0; k < dense.samples.binned_count(); ++k)
        sum += W.value((Vec3f(dense.samples.x()[k], dense.samples.y()[k], dense.samples.z()[k]) - x).norm());
      return static_cast<float>(1.0 / sum);
    };
    std::size_t pairs = 0, beyond_h = 0;
    for (std::uint32_t s = 0; s < few.size(); ++s) {
      const Vec3f p = few[wide.grid.order()[s]];
      const Vec3f c = p + Vec3f(shift[3 * s], shift[3 * s + 1], shift[3 * s + 2]);
      const float rad = h + extra[s];
      std::vector<std::array<float, 4>> expected;
      for (std::size_t q = 0; q < dense.samples.binned_count(); ++q) {
        const Vec3f x(dense.samples.x()[q], dense.samples.y()[q], dense.samples.z()[q]);
        if ((x - c).squaredNorm() < rad * rad) {
          expected.push_back({x.x(), x.y(), x.z(), volume_at(x)});
          beyond_h += (x - p).norm() >= h;
        }
      }
      std::sort(expected.begin(), expected.end());
      pairs += expect_same_samples(listed_samples(wide.samples, s), expected, s);
    }
    EXPECT_GT(pairs, 1000u) << (moving ? "moving" : "still");
    EXPECT_GT(beyond_h, 500u) << "the widened lists must reach samples beyond h";
  }
}

// On a still surface the binning is reused while the grid's frame stays the same (lattice-aligned
// grids over a fluid that moved within its cells), and redone when the frame or the shape changes;
// every bind gives exactly what a fresh BoundarySamples gives for the same grid.
TEST(Boundary, StillSurfaceBinningIsReusedOnlyForTheSameFrameAndShape) {
  const float d = 0.002f, h = 2 * d;
  SurfaceMesh mesh;
  TissueSurface liver;
  ASSERT_NO_FATAL_FAILURE(load_surface("liver_openhelp_2052.stl", mesh, liver));
  std::vector<Vec3f> pts = points_near_vertices(mesh.vertices, 7, 0.6f * h, 5);
  const CubicSplineKernel W(h);
  GridSettings gs;
  gs.cell_size = h;
  gs.lattice_origin = true;
  auto build = [&](UniformGrid& g, const std::vector<Vec3f>& p) { build_grid(g, p, gs); };
  // Sampled on the first shape, as s below (the samples keep their barycentric coordinates; a
  // sliver's are chosen from its shape when the surface is sampled).
  BoundarySamples sampled;
  sampled.place(liver, d, 0.001f);
  // What the same samples bind when bound for the first time, for the same shape and grid:
  // lists, positions, volumes.
  auto expect_same_as_fresh = [&](const BoundarySamples& s, const UniformGrid& g, const char* when,
                                  bool exact_volumes = true) {
    SCOPED_TRACE(when);
    BoundarySamples fresh = sampled;
    fresh.place(liver, d, 0.001f);
    BoundaryStats st;
    ASSERT_TRUE(fresh.bind(g, W, 0, st).ok());
    ASSERT_EQ(st.binnings_reused, 0u);
    ASSERT_EQ(s.binned_count(), fresh.binned_count());
    ASSERT_TRUE(std::equal(s.offsets().begin(), s.offsets().end(), fresh.offsets().begin(), fresh.offsets().end()));
    ASSERT_TRUE(std::equal(s.indices().begin(), s.indices().end(), fresh.indices().begin(), fresh.indices().end()));
    std::size_t active = 0;
    for (std::uint32_t q : s.indices()) {
      ASSERT_EQ(s.x()[q], fresh.x()[q]);
      ASSERT_EQ(s.z()[q], fresh.z()[q]);
      if (exact_volumes)
        ASSERT_EQ(s.volume()[q], fresh.volume()[q]);
      else
        ASSERT_NEAR(s.volume()[q], fresh.volume()[q], 1e-5f * fresh.volume()[q]);
      // The record the pair sums read: the same position and volume.
      const float want[4] = {s.x()[q], s.y()[q], s.z()[q], s.volume()[q]};
      for (int f = 0; f < 4; ++f) ASSERT_EQ(s.records()[4 * q + f], want[f]) << "record of sample " << q;
      ++active;
    }
    EXPECT_GT(active, 1000u);
    // A sample no particle lists has no volume (a bind that reuses the last one's volumes must
    // clear those of the samples that are no longer listed).
    std::vector<std::uint8_t> listed(s.binned_count(), 0);
    for (std::uint32_t q : s.indices()) listed[q] = 1;
    for (std::uint32_t q = 0; q < s.binned_count(); ++q) {
      if (!listed[q]) {
        ASSERT_EQ(s.volume()[q], 0.0f) << "unlisted sample " << q;
      }
    }
  };
  UniformGrid g;
  build(g, pts);
  BoundarySamples s;
  BoundaryStats st;
  s.place(liver, d, 0.001f);
  ASSERT_TRUE(s.bind(g, W, 0, st).ok());
  EXPECT_EQ(st.binnings_reused, 0u);
  // The fluid moves a little, within its cells' frame: the first point holds the minimum and the
  // last the maximum, so moving the others inwards keeps origin and dims.
  std::vector<Vec3f> moved = pts;
  Aabb box;
  for (const Vec3f& p : pts) box.extend(p);
  const Vec3f mid = 0.5f * (box.lo + box.hi);
  for (Vec3f& p : moved)
    if ((p.array() > box.lo.array()).all() && (p.array() < box.hi.array()).all()) p += 0.02f * (mid - p);
  UniformGrid g2;
  build(g2, moved);
  ASSERT_EQ(g2.origin(), g.origin());
  ASSERT_EQ(g2.dims(), g.dims());
  s.place(liver, d, 0.001f);
  st = {};
  ASSERT_TRUE(s.bind(g2, W, 0, st).ok());
  EXPECT_EQ(st.binnings_reused, 1u) << "same shape, same frame";
  expect_same_as_fresh(s, g2, "reused");
  // A particle farther out: the frame grows, the binning is redone.
  moved.push_back(box.hi + Vec3f::Constant(3 * h));
  UniformGrid g3;
  build(g3, moved);
  s.place(liver, d, 0.001f);
  st = {};
  ASSERT_TRUE(s.bind(g3, W, 0, st).ok());
  EXPECT_EQ(st.binnings_reused, 0u) << "another frame";
  expect_same_as_fresh(s, g3, "new frame");
  // The surface moves (same frame): redone. The next bind at the same positions (the surface
  // has not moved since the last bind, though its last step's motion is not zero) keeps all of
  // it in a steady part, which the binds after it reuse.
  std::vector<Vec3f> verts = mesh.vertices;
  for (Vec3f& v : verts) v.x() += 1e-4f;
  ASSERT_TRUE(liver.set_positions(verts).ok());
  for (int k = 0; k < 2; ++k) {
    s.place(liver, d, 0.001f);
    st = {};
    ASSERT_TRUE(s.bind(g3, W, 0, st).ok());
    EXPECT_EQ(st.binnings_reused, 0u) << "a moving surface, bind " << k;
    EXPECT_EQ(s.steady_count(), k == 0 ? 0u : s.binned_count()) << "bind " << k;
  }
  ASSERT_TRUE(liver.set_positions(verts).ok());  // still now
  for (int k = 0; k < 2; ++k) {
    s.place(liver, d, 0.001f);
    st = {};
    ASSERT_TRUE(s.bind(g3, W, 0, st).ok());
    EXPECT_EQ(st.binnings_reused, 1u) << "still, bind " << k;
  }
  // Its volumes were summed while it moved (another binned order) and are cached for this shape:
  // equal to rounding.
  expect_same_as_fresh(s, g3, "still again", false);
}

// A still tray under a moving liver, one surface: the tray's samples stay binned (the steady
// part) while the liver's are binned every bind, and the tray's volumes are kept exactly while no
// liver sample comes within h of them. Every bind, also after the fluid's frame grew, gives what a
// fresh BoundarySamples gives for the same shape and grid: the same samples listed for every
// particle, with exactly summed volumes (area carry off, so nothing is approximate).
TEST(Boundary, SteadyTrayUnderAMovingLiverBindsLikeAFreshBinding) {
  const float d = 0.002f, h = 2 * d;
  SurfaceMesh liver_mesh;
  ASSERT_TRUE(apps::load_data_mesh("liver_openhelp_2052.stl", liver_mesh).ok());
  Aabb lb;
  for (const Vec3f& v : liver_mesh.vertices) lb.extend(v);
  // Tray floor 1 mm under the liver's lowest point, walls around it.
  const SurfaceMesh tray = apps::open_box(Vec3f(lb.lo.x() - 0.01f, lb.lo.y() - 0.01f, lb.lo.z() - 0.001f),
                                          Vec3f(lb.hi.x() + 0.01f, lb.hi.y() + 0.01f, lb.hi.z()), 0.02f);
  SurfaceMesh mesh = liver_mesh;
  const auto v0 = static_cast<std::uint32_t>(mesh.vertices.size());
  mesh.vertices.insert(mesh.vertices.end(), tray.vertices.begin(), tray.vertices.end());
  for (const Triangle& t : tray.triangles) mesh.triangles.push_back({t[0] + v0, t[1] + v0, t[2] + v0});
  TissueSurface surface;
  ASSERT_TRUE(surface.set_mesh(mesh).ok());
  // Blood on and around the liver and on the floor, far from the liver too.
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1, 1), unit(0, 1);
  std::vector<Vec3f> pts;
  for (std::size_t v = 0; v < liver_mesh.vertices.size(); v += 5)
    pts.push_back(liver_mesh.vertices[v] + 0.6f * h * Vec3f(u(rng), u(rng), u(rng)));
  for (int i = 0; i < 1500; ++i)
    pts.emplace_back(lb.lo.x() - 0.008f + unit(rng) * (lb.hi.x() - lb.lo.x() + 0.016f),
                     lb.lo.y() - 0.008f + unit(rng) * (lb.hi.y() - lb.lo.y() + 0.016f),
                     lb.lo.z() + 0.3f * h * unit(rng));
  const CubicSplineKernel W(h);
  GridSettings gs;
  gs.cell_size = h;
  gs.lattice_origin = true;
  auto build = [&](UniformGrid& g, const std::vector<Vec3f>& p) { build_grid(g, p, gs); };
  UniformGrid grid;
  build(grid, pts);
  BoundarySamples sampled;  // placed on the rest shape, never bound
  sampled.place(surface, d, 0.001f);
  BoundarySamples s;
  s.set_carry_volumes(false);
  std::size_t reused = 0, kept = 0, pairs = 0;
  std::vector<Vec3f> verts = mesh.vertices;
  for (int bind = 0; bind < 12; ++bind) {
    SCOPED_TRACE(bind);
    // The liver rests on the floor first (steady like the tray), is then lifted by 0.6 h
    // (the floor's samples under it lose neighbours they had) and sinks and spreads a little every
    // step; the tray stays.
    for (std::size_t v = 0; bind > 0 && v < liver_mesh.vertices.size(); ++v) {
      const Vec3f& r = liver_mesh.vertices[v];
      const float a = 0.004f * bind;
      verts[v] = Vec3f(r.x() * (1 + 0.5f * a), r.y() * (1 + 0.5f * a),
                       lb.lo.z() + 0.6f * h + (r.z() - lb.lo.z()) * (1 - a));
    }
    ASSERT_TRUE(surface.set_positions(verts).ok());
    if (bind == 8) {  // a drop far out: the frame grows, its origin moves
      const Vec3f before = grid.origin();
      pts.push_back(lb.lo - Vec3f::Constant(3 * UniformGrid::kFrameSnap * h));
      build(grid, pts);
      ASSERT_NE(grid.origin(), before);
    }
    s.place(surface, d, 0.001f);
    BoundaryStats st;
    ASSERT_TRUE(s.bind(grid, W, 0, st).ok());
    reused += st.binnings_reused;
    kept += st.volumes_kept;
    if (bind > 0) {
      EXPECT_GT(s.steady_count(), 0u) << "the tray's samples are steady";
    }
    // Sampled on the first shape like s (the samples keep their barycentric coordinates), bound
    // for the first time now.
    BoundarySamples fresh = sampled;
    fresh.set_carry_volumes(false);
    fresh.place(surface, d, 0.001f);
    BoundaryStats fs;
    ASSERT_TRUE(fresh.bind(grid, W, 0, fs).ok());
    ASSERT_EQ(s.indices().size(), fresh.indices().size());
    for (std::uint32_t p = 0; p < pts.size(); ++p)
      pairs += expect_same_samples(listed_samples(s, p), listed_samples(fresh, p), p);
    if (HasFailure()) return;  // one bind's differences are enough
  }
  EXPECT_GE(reused, 9u) << "the steady part is kept between binds (and rebuilt for the new frame)";
  EXPECT_GT(kept, 1000u) << "tray volumes kept exactly";
  EXPECT_GT(pairs, 20000u);
}

TEST(Boundary, OneSetOfSamplesGivenTwoSurfacesInTurnFollowsTheOneItIsGiven) {
  // Two still surfaces of the same triangle list, each set once (their versions were both 1 while
  // each surface counted its own), the second stretched by 3% about a vertex (other volumes, not
  // just other positions): one set of samples placed on each in turn must bind what a fresh set
  // binds for that surface.
  const float d = 0.002f, h = 2 * d;
  SurfaceMesh mesh;
  TissueSurface a, b;
  ASSERT_NO_FATAL_FAILURE(load_surface("liver_openhelp_2052.stl", mesh, a));
  SurfaceMesh shifted = mesh;
  for (Vec3f& v : shifted.vertices) v = mesh.vertices[0] + 1.03f * (v - mesh.vertices[0]);
  ASSERT_TRUE(b.set_mesh(shifted).ok());
  const std::vector<Vec3f> pts = points_near_vertices(mesh.vertices, 5, 0.6f * h, 11);
  GridSettings gs;
  gs.cell_size = h;
  gs.lattice_origin = true;
  UniformGrid g;
  ASSERT_NO_FATAL_FAILURE(build_grid(g, pts, gs));
  const CubicSplineKernel W(h);
  BoundarySamples shared;
  for (const TissueSurface* s : {&a, &b, &a}) {
    SCOPED_TRACE(s == &a ? "first surface" : "second surface");
    BoundaryStats st, fresh_st;
    shared.place(*s, d, 0.001f);
    ASSERT_TRUE(shared.bind(g, W, 0, st).ok());
    BoundarySamples fresh;
    fresh.place(*s, d, 0.001f);
    ASSERT_TRUE(fresh.bind(g, W, 0, fresh_st).ok());
    ASSERT_EQ(shared.binned_count(), fresh.binned_count());
    ASSERT_TRUE(std::equal(shared.indices().begin(), shared.indices().end(), fresh.indices().begin(), fresh.indices().end()));
    ASSERT_GT(shared.indices().size(), 1000u);
    for (std::uint32_t q : shared.indices()) {
      ASSERT_EQ(shared.x()[q], fresh.x()[q]);
      ASSERT_EQ(shared.y()[q], fresh.y()[q]);
      ASSERT_EQ(shared.z()[q], fresh.z()[q]);
      ASSERT_EQ(shared.volume()[q], fresh.volume()[q]);
    }
  }
}

TEST(Boundary, VolumesAreCachedOnAStillSurfaceAndRecomputedWhenItMovesOrIsCut) {
  const float d = 0.002f, h = 2 * d;
  TissueSurface floor;
  ASSERT_TRUE(floor.set_mesh(apps::open_box(Vec3f(0, 0, 0), Vec3f(0.02f, 0.02f, 0.02f))).ok());
  std::vector<Vec3f> pts;
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 8; ++j) pts.emplace_back(0.002f + i * d, 0.002f + j * d, 0.002f);
  Bound b;
  bind_samples(pts, floor, d, h, b);
  ASSERT_GT(b.stats.volumes_computed, 0u);
  const std::size_t samples = b.stats.samples;
  // Same shape: nothing recomputed, same answer.
  const float before = boundary_density(b, 0, pts[b.grid.order()[0]], h);
  b.stats = {};
  b.samples.place(floor, d, 0.0f);
  ASSERT_TRUE(b.samples.bind(b.grid, CubicSplineKernel(h), 0, b.stats).ok());
  EXPECT_EQ(b.stats.volumes_computed, 0u);
  EXPECT_FLOAT_EQ(boundary_density(b, 0, pts[b.grid.order()[0]], h), before);
  // Moved (lifted 0.5 mm, a rigid motion: areas unchanged): volumes carried over by the area
  // ratio, samples moved with the vertices, velocity known.
  std::vector<Vec3f> lifted(floor.vertices().begin(), floor.vertices().end());
  for (Vec3f& v : lifted) v.z() += 0.0005f;
  ASSERT_TRUE(floor.set_positions(lifted).ok());
  b.stats = {};
  b.samples.place(floor, d, 0.001f);
  ASSERT_TRUE(b.samples.bind(b.grid, CubicSplineKernel(h), 0, b.stats).ok());
  EXPECT_EQ(b.stats.volumes_computed, 0u);
  EXPECT_GT(b.stats.volumes_scaled, 0u);
  // Every sample a fluid particle reads moves with the vertices.
  ASSERT_FALSE(b.samples.indices().empty());
  for (std::uint32_t q : b.samples.indices()) ASSERT_NEAR(b.samples.vz()[q], 0.5f, 1e-3f);
  // Still rigid, but kVolumeRefreshShapes shapes after the exact sums: summed again.
  for (std::uint64_t k = 1; k < BoundarySamples::kVolumeRefreshShapes; ++k) {
    for (Vec3f& v : lifted) v.z() += 0.0001f;
    ASSERT_TRUE(floor.set_positions(lifted).ok());
    b.stats = {};
    b.samples.place(floor, d, 0.001f);
    ASSERT_TRUE(b.samples.bind(b.grid, CubicSplineKernel(h), 0, b.stats).ok());
    if (k + 1 < BoundarySamples::kVolumeRefreshShapes) {
      EXPECT_EQ(b.stats.volumes_computed, 0u) << k;
    }
  }
  EXPECT_GT(b.stats.volumes_computed, 0u);
  EXPECT_EQ(b.stats.volumes_scaled, 0u);
  // Stretched by 2% in x (beyond the strain tolerance): summed again at once.
  for (Vec3f& v : lifted) v.x() *= 1.02f;
  ASSERT_TRUE(floor.set_positions(lifted).ok());
  b.stats = {};
  b.samples.place(floor, d, 0.001f);
  ASSERT_TRUE(b.samples.bind(b.grid, CubicSplineKernel(h), 0, b.stats).ok());
  EXPECT_GT(b.stats.volumes_computed, 0u);
  // Cut: a new triangle list (the floor only) is resampled on the next place.
  SurfaceMesh half;
  half.vertices.assign(floor.vertices().begin(), floor.vertices().end());
  half.triangles.assign(floor.triangles().begin(), floor.triangles().begin() + 2);
  ASSERT_TRUE(floor.set_mesh(half).ok());
  b.stats = {};
  b.samples.place(floor, d, 0.0f);
  ASSERT_TRUE(b.samples.bind(b.grid, CubicSplineKernel(h), 0, b.stats).ok());
  EXPECT_LT(b.stats.samples, samples);
  EXPECT_GT(b.stats.samples, 0u);
}

// What a bind keeps from the last one instead of filling again: an unlisted sample's volume is
// zero, a listed one's positive; on a still surface every sample's velocity is zero, also after
// the surface moved and came to rest and the fluid moved elsewhere (other samples listed).
TEST(Boundary, UnlistedVolumesAndAStillSurfacesVelocitiesStayZeroOverBinds) {
  const float d = 0.002f, h = 2 * d;
  SurfaceMesh mesh;
  TissueSurface liver;
  ASSERT_NO_FATAL_FAILURE(load_surface("liver_openhelp_4410.stl", mesh, liver));
  std::vector<Vec3f> moved = mesh.vertices;
  for (Vec3f& v : moved) v += Vec3f(0.0003f, 0.0f, -0.0002f);
  Bound b;
  BoundarySamples& bs = b.samples;
  auto check = [&](const char* when, bool still) {
    SCOPED_TRACE(when);
    std::vector<std::uint8_t> listed(bs.binned_count(), 0);
    for (std::uint32_t q : bs.indices()) listed[q] = 1;
    std::size_t n = 0;
    for (std::uint32_t q = 0; q < bs.binned_count(); ++q) {
      if (!listed[q]) {
        ASSERT_EQ(bs.volume()[q], 0.0f) << "unlisted sample " << q;
        continue;
      }
      ++n;
      ASSERT_GT(bs.volume()[q], 0.0f) << "listed sample " << q;
      if (still) {
        ASSERT_EQ(bs.vx()[q], 0.0f);
        ASSERT_EQ(bs.vy()[q], 0.0f);
        ASSERT_EQ(bs.vz()[q], 0.0f);
      } else {
        ASSERT_NEAR(bs.vx()[q], 0.3f, 1e-3f);  // 0.3 mm over the 1 ms step
      }
    }
    EXPECT_GT(n, 500u);
  };
  // Three fluids in turn (different samples listed), the surface still, moving, at rest again.
  const std::vector<Vec3f> a = random_points_in_box(mesh.vertices, 3000, 3), c = random_points_in_box(mesh.vertices, 1500, 4);
  bind_samples(a, liver, d, h, b);
  check("still, first fluid", true);
  ASSERT_TRUE(liver.set_positions(moved).ok());
  bind_samples(c, liver, d, h, b);
  check("moving, second fluid", false);
  ASSERT_TRUE(liver.set_positions(moved).ok());  // at rest in the moved shape
  bind_samples(a, liver, d, h, b);
  check("at rest again, first fluid", true);
  bind_samples(c, liver, d, h, b);
  check("at rest, second fluid", true);
  bind_samples({}, liver, d, h, b);
  EXPECT_TRUE(bs.indices().empty());
  bind_samples(a, liver, d, h, b);
  check("after an empty fluid", true);
}

TEST(Boundary, ListsVolumesAndVelocitiesDoNotDependOnTheThreadCount) {
  const float d = 0.002f, h = 2 * d;
  SurfaceMesh mesh;
  TissueSurface liver;
  ASSERT_NO_FATAL_FAILURE(load_surface("liver_openhelp_13070.stl", mesh, liver));
  // A moving surface (every vertex 0.3 mm along x over the step): velocities are computed.
  std::vector<Vec3f> moved = mesh.vertices;
  for (Vec3f& v : moved) v.x() += 0.0003f;
  ASSERT_TRUE(liver.set_positions(moved).ok());
  const std::vector<Vec3f> pts = random_points_in_box(moved, 20000, 11);
  Bound one;
  bind_samples(pts, liver, d, h, one, 1);
  ASSERT_GT(one.stats.active, 10000u);
  // Two threads, and three (more than the cores here: each thread of the lists' pass marks the
  // samples it lists in an array of its own, which the compaction joins).
  for (int threads : {2, 3}) {
    SCOPED_TRACE(threads);
    Bound two;
    bind_samples(pts, liver, d, h, two, threads);
    ASSERT_EQ(one.stats.active, two.stats.active);
    ASSERT_TRUE(std::equal(one.samples.offsets().begin(), one.samples.offsets().end(), two.samples.offsets().begin(),
                           two.samples.offsets().end()));
    ASSERT_TRUE(std::equal(one.samples.indices().begin(), one.samples.indices().end(), two.samples.indices().begin(),
                           two.samples.indices().end()));
    for (std::uint32_t q : one.samples.indices()) {
      ASSERT_EQ(one.samples.volume()[q], two.samples.volume()[q]);
      ASSERT_EQ(one.samples.vx()[q], two.samples.vx()[q]);
      ASSERT_NEAR(one.samples.vx()[q], 0.3f, 1e-3f);  // 0.3 mm over the 1 ms step
    }
  }
}

TEST(Boundary, AreaScaledVolumesOnADeformingLiverStayWithinAPercentOfExactSums) {
  // The demo's squash (12% at 3 Hz, vertex speeds up to ~0.4 m/s), stepped at the real-time
  // bench's dt: volumes carried over by the area ratio between exact sums must stay close to
  // those of the same samples summed exactly at every step.
  apps::LiverPour scene;
  ASSERT_TRUE(apps::make_liver_pour("liver_openhelp_2052.stl", 0.001f, 0.004f, 1000, scene).ok());
  const float d = 0.002f, h = 2 * d, dt = 3.3e-4f;
  const double t0 = 0.05;  // near the squash's fastest phase
  SurfaceMesh start = scene.rest;
  scene.deformed(t0, start.vertices);
  TissueSurface liver;
  ASSERT_TRUE(liver.set_mesh(start).ok());
  // "Fluid" points over the whole liver, so that every sample near the surface is bound.
  const std::vector<Vec3f> pts = random_points_in_box(scene.rest.vertices, 20000, 7);
  Bound carried, exact;
  exact.samples.set_carry_volumes(false);
  bind_samples(pts, liver, d, h, carried);
  bind_samples(pts, liver, d, h, exact);
  std::vector<Vec3f> shape;
  double worst = 0.0;
  std::size_t scaled = 0, compared = 0;
  for (int step = 1; step <= 24; ++step) {
    scene.deformed(t0 + step * dt, shape);
    ASSERT_TRUE(liver.set_positions(shape).ok());
    for (Bound* b : {&carried, &exact}) {
      b->stats = {};
      b->samples.place(liver, d, dt);
      ASSERT_TRUE(b->samples.bind(b->grid, CubicSplineKernel(h), 0, b->stats).ok());
    }
    scaled += carried.stats.volumes_scaled;
    EXPECT_EQ(exact.stats.volumes_scaled, 0u);
    ASSERT_EQ(exact.samples.binned_count(), carried.samples.binned_count());
    for (std::size_t q = 0; q < exact.samples.binned_count(); ++q) {
      if (exact.samples.volume()[q] <= 0.0f) continue;  // not read by the fluid
      const double e = std::abs(double(carried.samples.volume()[q]) / exact.samples.volume()[q] - 1.0);
      worst = std::max(worst, e);
      ++compared;
    }
  }
  EXPECT_GT(scaled, compared / 2) << "most volumes should have been carried over";
  EXPECT_LT(worst, 0.01) << "carried-over volumes drifted from the exact sums";
  std::cout << "[ volumes ] " << compared << " compared, " << scaled << " carried over, worst " << 100 * worst << "%\n";
}

// Whatever a triangle's shape (equilateral to needles a thousandth as wide as long, obtuse ones,
// a half to forty spacings long), its samples lie on it and cover it: no point of the triangle is
// farther than 1.5 spacings from a sample, and there are about as many as its area and length
// ask for, never the n^2 that its length alone would give a sliver.
TEST(Boundary, AnyTrianglesSamplesLieOnItAndCoverIt) {
  const float d = 0.002f;
  std::mt19937 rng(17);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  double worst_gap = 0.0, worst_ratio = 0.0;
  for (int trial = 0; trial < 300; ++trial) {
    const float L = d * (0.5f + 39.5f * u(rng) * u(rng));
    const float H = L * std::pow(10.0f, -3.0f * u(rng));
    const float foot = L * (-0.2f + 1.4f * u(rng));
    // A random rotation (an orthonormal frame from a random axis pair) and offset.
    Vec3f e1 = Vec3f(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f).normalized();
    Vec3f e2 = e1.cross(Vec3f(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f)).normalized();
    const Vec3f o(0.01f * u(rng), 0.01f * u(rng), 0.01f * u(rng));
    SurfaceMesh tri;
    tri.vertices = {o, o + L * e1, o + foot * e1 + H * e2};
    tri.triangles = {{0, 1, 2}};
    TissueSurface surface;
    ASSERT_TRUE(surface.set_mesh(tri).ok());
    if (surface.degenerate_count() > 0) continue;
    // Particles at the triangle's corners, a spacing off its plane: the grid's frame holds it.
    const Vec3f n = e1.cross(e2).normalized();
    std::vector<Vec3f> pts;
    for (const Vec3f& v : tri.vertices) pts.push_back(v + d * n), pts.push_back(v - d * n);
    Bound b;
    ASSERT_NO_FATAL_FAILURE(bind_samples(pts, surface, d, 2 * d, b));
    const std::size_t count = b.samples.binned_count();
    ASSERT_EQ(count, b.stats.samples) << "trial " << trial << ": every sample binned";
    std::vector<Vec3f> at;
    for (std::uint32_t q = 0; q < count; ++q) {
      const Vec3f w = b.samples.weights_of(q);
      ASSERT_TRUE(w.minCoeff() >= 0.0f && std::fabs(w.sum() - 1.0f) < 1e-5f) << "trial " << trial;
      at.emplace_back(b.samples.x()[q], b.samples.y()[q], b.samples.z()[q]);
      const Vec3f want = w[0] * tri.vertices[0] + w[1] * tri.vertices[1] + w[2] * tri.vertices[2];
      ASSERT_LT((at.back() - want).norm(), 1e-6f) << "trial " << trial << ": the sample stands at its weights";
    }
    // The farthest of 400 random points of the triangle from its nearest sample.
    for (int k = 0; k < 400; ++k) {
      float s = u(rng), t = u(rng);
      if (s + t > 1.0f) s = 1.0f - s, t = 1.0f - t;
      const Vec3f p = tri.vertices[0] + s * (tri.vertices[1] - tri.vertices[0]) + t * (tri.vertices[2] - tri.vertices[0]);
      float nearest = 1e30f;
      for (const Vec3f& a : at) nearest = std::min(nearest, (a - p).norm());
      worst_gap = std::max(worst_gap, static_cast<double>(nearest / d));
      ASSERT_LE(nearest, 1.5f * d) << "trial " << trial << ": L " << L / d << " d, H " << H / d << " d, foot " << foot / L
                                   << " L; " << count << " samples";
    }
    // At most a few times what the area and length need (one per spacing^2, one per spacing along).
    const float longest = std::max({L, (tri.vertices[2] - tri.vertices[0]).norm(), (tri.vertices[2] - tri.vertices[1]).norm()});
    const double need = 0.5 * L * H / (d * d) + longest / d + 1.0;
    EXPECT_LE(static_cast<double>(count), 4.0 * need) << "trial " << trial << ": L " << L / d << " d, H " << H / d << " d";
    worst_ratio = std::max(worst_ratio, static_cast<double>(count) / need);
  }
  std::cout << "[ triangles ] 300 shapes: farthest point from a sample " << worst_gap
            << " spacings; at most " << worst_ratio << "x the samples area and length need\n";
}
