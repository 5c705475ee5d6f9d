#include "workloads.hpp"

#include "validation.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

namespace hemo::apps {

PointCloud jittered_lattice(std::size_t n, float d, float jitter, std::uint32_t seed, bool shuffle) {
  PointCloud c;
  const std::size_t side = static_cast<std::size_t>(std::ceil(std::cbrt(static_cast<double>(n)) - 1e-9));
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-jitter * d, jitter * d);
  c.x.reserve(n);
  c.y.reserve(n);
  c.z.reserve(n);
  for (std::size_t k = 0; k < side && c.size() < n; ++k)
    for (std::size_t j = 0; j < side && c.size() < n; ++j)
      for (std::size_t i = 0; i < side && c.size() < n; ++i) {
        c.x.push_back(d * static_cast<float>(i) + u(rng));
        c.y.push_back(d * static_cast<float>(j) + u(rng));
        c.z.push_back(d * static_cast<float>(k) + u(rng));
      }
  if (shuffle) {
    std::vector<std::uint32_t> perm(c.size());
    std::iota(perm.begin(), perm.end(), 0u);
    std::shuffle(perm.begin(), perm.end(), rng);
    PointCloud s;
    s.x.resize(c.size());
    s.y.resize(c.size());
    s.z.resize(c.size());
    for (std::size_t i = 0; i < c.size(); ++i) {
      s.x[i] = c.x[perm[i]];
      s.y[i] = c.y[perm[i]];
      s.z[i] = c.z[perm[i]];
    }
    return s;
  }
  return c;
}

std::size_t add_fluid_block(ParticleSet& ps, const FluidSettings& s, const Vec3f& lo,
                            const Vec3f& hi, const Vec3f& velocity) {
  const float d = s.spacing(), r = s.particle_radius;
  const Vec3f ext = hi - lo;
  Vec3i cnt;
  for (int a = 0; a < 3; ++a) cnt[a] = std::max(0, static_cast<int>(std::floor(ext[a] / d + 1e-4f)));
  const float m = s.particle_mass();
  std::size_t added = 0;
  for (int k = 0; k < cnt.z(); ++k)
    for (int j = 0; j < cnt.y(); ++j)
      for (int i = 0; i < cnt.x(); ++i) {
        ps.add(lo + Vec3f(r + d * i, r + d * j, r + d * k), velocity, m);
        ++added;
      }
  return added;
}

FluidSettings collapsing_column(ParticleSet& ps, float particle_radius, float width, float depth,
                                float height, float box_length) {
  FluidSettings s;
  s.particle_radius = particle_radius;
  s.domain.enabled = true;
  s.domain.box.lo = Vec3f::Zero();
  s.domain.box.hi = Vec3f(box_length, depth, 1.5f * height);
  add_fluid_block(ps, s, Vec3f::Zero(), Vec3f(width, depth, height));
  return s;
}

}  // namespace hemo::apps

#include <map>
#include <unordered_map>

namespace hemo::apps {

Status load_data_mesh(const std::string& file, SurfaceMesh& mesh) {
  return load_mesh(std::filesystem::path(HEMO_DATA_DIR) / "meshes" / file, mesh, {0.001f, true});
}

SurfaceMesh subdivide(const SurfaceMesh& m) {
  SurfaceMesh out;
  out.vertices = m.vertices;
  std::unordered_map<std::uint64_t, std::uint32_t> mid;
  auto midpoint = [&](std::uint32_t a, std::uint32_t b) {
    const std::uint64_t key = (std::uint64_t{std::min(a, b)} << 32) | std::max(a, b);
    auto [it, inserted] = mid.try_emplace(key, static_cast<std::uint32_t>(out.vertices.size()));
    if (inserted) out.vertices.push_back(0.5f * (m.vertices[a] + m.vertices[b]));
    return it->second;
  };
  out.triangles.reserve(4 * m.triangles.size());
  for (const Triangle& t : m.triangles) {
    const std::uint32_t ab = midpoint(t[0], t[1]), bc = midpoint(t[1], t[2]), ca = midpoint(t[2], t[0]);
    out.triangles.push_back({t[0], ab, ca});
    out.triangles.push_back({ab, t[1], bc});
    out.triangles.push_back({ca, bc, t[2]});
    out.triangles.push_back({ab, bc, ca});
  }
  return out;
}

ParticleArrays blood_on_organ(const SurfaceMesh& organ, std::size_t n, float r, int layers) {
  const float d = 2.0f * r;
  Aabb box;
  for (const Vec3f& v : organ.vertices) box.extend(v);
  // Bin triangles in xy, then the top surface height of each lattice column by ray casting.
  const float cell = 4.0f * d;
  const int nx = static_cast<int>((box.hi.x() - box.lo.x()) / cell) + 1;
  const int ny = static_cast<int>((box.hi.y() - box.lo.y()) / cell) + 1;
  std::vector<std::vector<std::uint32_t>> bins(static_cast<std::size_t>(nx) * ny);
  for (std::uint32_t t = 0; t < organ.triangles.size(); ++t) {
    Aabb tb;
    for (std::uint32_t i : organ.triangles[t]) tb.extend(organ.vertices[i]);
    for (int j = static_cast<int>((tb.lo.y() - box.lo.y()) / cell); j <= static_cast<int>((tb.hi.y() - box.lo.y()) / cell); ++j)
      for (int i = static_cast<int>((tb.lo.x() - box.lo.x()) / cell); i <= static_cast<int>((tb.hi.x() - box.lo.x()) / cell); ++i)
        bins[static_cast<std::size_t>(j) * nx + i].push_back(t);
  }
  auto top_z = [&](float x, float y, float& z) {
    const int i = static_cast<int>((x - box.lo.x()) / cell), j = static_cast<int>((y - box.lo.y()) / cell);
    bool hit = false;
    z = -1e30f;
    for (std::uint32_t t : bins[static_cast<std::size_t>(j) * nx + i]) {
      const Vec3f& A = organ.vertices[organ.triangles[t][0]];
      const Vec3f& B = organ.vertices[organ.triangles[t][1]];
      const Vec3f& C = organ.vertices[organ.triangles[t][2]];
      const double w0 = (double(B.x()) - x) * (double(C.y()) - y) - (double(B.y()) - y) * (double(C.x()) - x);
      const double w1 = (double(C.x()) - x) * (double(A.y()) - y) - (double(C.y()) - y) * (double(A.x()) - x);
      const double w2 = (double(A.x()) - x) * (double(B.y()) - y) - (double(A.y()) - y) * (double(B.x()) - x);
      const double s = w0 + w1 + w2;
      if (s == 0.0 || !((w0 >= 0 && w1 >= 0 && w2 >= 0) || (w0 <= 0 && w1 <= 0 && w2 <= 0))) continue;
      z = std::max(z, static_cast<float>((w0 * A.z() + w1 * B.z() + w2 * C.z()) / s));
      hit = true;
    }
    return hit;
  };
  Vec3f peak = organ.vertices.front();
  for (const Vec3f& v : organ.vertices)
    if (v.z() > peak.z()) peak = v;
  struct Column {
    float dist2, x, y, z;
  };
  std::vector<Column> cols;
  for (float y = box.lo.y() + 0.5f * d; y < box.hi.y(); y += d)
    for (float x = box.lo.x() + 0.5f * d; x < box.hi.x(); x += d) {
      float z;
      if (top_z(x, y, z)) cols.push_back({(x - peak.x()) * (x - peak.x()) + (y - peak.y()) * (y - peak.y()), x, y, z});
    }
  std::sort(cols.begin(), cols.end(), [](const Column& a, const Column& b) { return a.dist2 < b.dist2; });
  const std::size_t n_stream = n * 15 / 100, n_film = n - n_stream;
  const int L = std::max<int>(layers, static_cast<int>((n_film + cols.size() - 1) / std::max<std::size_t>(cols.size(), 1)));
  ParticleArrays p;
  const float fall = 0.0002f;  // m moved during the step
  auto add = [&](const Vec3f& e) {
    p.x.push_back(e.x()); p.y.push_back(e.y()); p.z.push_back(e.z());
    p.px.push_back(e.x()); p.py.push_back(e.y()); p.pz.push_back(e.z() + fall);
  };
  const std::size_t cols_used = std::min(cols.size(), (n_film + L - 1) / L);
  for (std::size_t c = 0; c < cols_used && p.size() < n_film; ++c)
    for (int k = 0; k < L && p.size() < n_film; ++k) add(Vec3f(cols[c].x, cols[c].y, cols[c].z + r + k * d));
  // Stream: a cylinder of radius 3d above the peak, from 2d above the film upwards.
  const float z0 = peak.z() + (L + 1) * d;
  for (int level = 0; p.size() < n; ++level)
    for (int j = -3; j <= 3 && p.size() < n; ++j)
      for (int i = -3; i <= 3 && p.size() < n; ++i)
        if (i * i + j * j <= 9) add(Vec3f(peak.x() + i * d, peak.y() + j * d, z0 + level * d));
  return p;
}

}  // namespace hemo::apps

namespace hemo::apps {

void LiverPour::deformed(double t, std::vector<Vec3f>& out) const {
  const double s = std::sin(2.0 * 3.14159265358979 * frequency * t);
  const float k = static_cast<float>(amplitude * s * s);
  out.resize(rest.vertices.size());
  for (std::size_t v = 0; v < out.size(); ++v) {
    const Vec3f d = rest.vertices[v] - center;
    out[v] = center + Vec3f(d.x() * (1 + 0.5f * k), d.y() * (1 + 0.5f * k), d.z() * (1 - k));
  }
}

SurfaceMesh LiverPour::in_tray() const {
  // Blood that runs off the liver lands on surfaces, not on the domain's clamp. (A 2 mm slit
  // under a squashed liver squeezed blood out at tens of m/s.) With the walls on the clamp's
  // faces, particles pressed into a corner were clamped onto nearly the same point (0.04 mm
  // apart), where the kernel gradient vanishes and the density solver cannot part them: with the
  // collision response alone as the boundary the blood reached 954 m/s.
  SurfaceMesh mesh = rest;
  const Aabb& b = settings.fluid.domain.box;
  const float inset = 2.0f * settings.fluid.particle_radius;
  const SurfaceMesh tray = open_box(Vec3f(b.lo.x() + inset, b.lo.y() + inset, b.lo.z() + inset),
                                    Vec3f(b.hi.x() - inset, b.hi.y() - inset, b.hi.z()), 0.02f);
  const auto v0 = static_cast<std::uint32_t>(mesh.vertices.size());
  mesh.vertices.insert(mesh.vertices.end(), tray.vertices.begin(), tray.vertices.end());
  for (const Triangle& t : tray.triangles) mesh.triangles.push_back({t[0] + v0, t[1] + v0, t[2] + v0});
  return mesh;
}

void LiverPour::deformed_in_tray(double t, const SurfaceMesh& liver_and_tray, std::vector<Vec3f>& out) const {
  deformed(t, out);  // the liver's vertices come first
  out.insert(out.end(), liver_and_tray.vertices.begin() + static_cast<std::ptrdiff_t>(rest.vertices.size()),
             liver_and_tray.vertices.end());
}

Status LiverPour::count_inside_liver(const Simulation& sim, TissueSurface& liver, std::size_t& inside) const {
  if (Status s = liver.set_positions(sim.tissue().vertices().first(rest.vertices.size())); !s) return s;
  const ParticleSet& ps = sim.particles();
  inside = count_inside(liver, ps.data(Field::X), ps.data(Field::Y), ps.data(Field::Z), ps.size());
  return {};
}

Status make_liver_pour(const std::string& mesh_file, float r, float nozzle_radius, std::size_t max_particles,
                       LiverPour& scene) {
  if (Status s = load_data_mesh(mesh_file, scene.rest); !s) return s;
  Aabb box;
  for (const Vec3f& v : scene.rest.vertices) box.extend(v);
  // Squash about the bottom centre, so the liver rests on the floor and its top moves most.
  scene.center = Vec3f(0.5f * (box.lo.x() + box.hi.x()), 0.5f * (box.lo.y() + box.hi.y()), box.lo.z());
  Vec3f peak = scene.rest.vertices.front();
  for (const Vec3f& v : scene.rest.vertices)
    if (v.z() > peak.z()) peak = v;
  SimulationSettings& s = scene.settings;
  s.fluid.particle_radius = r;
  s.fluid.domain.enabled = true;
  s.fluid.domain.box.lo = box.lo - Vec3f(0.04f, 0.04f, 0.0f) - Vec3f(0, 0, 2 * r);
  s.fluid.domain.box.hi = box.hi + Vec3f(0.04f, 0.04f, 0.08f);
  s.fluid.domain.friction = 0.3f;
  // Falls about 6 cm onto the liver: impact speed ~1.2 m/s; c = 10x the largest expected speed.
  s.fluid.speed_of_sound = 15.0f;
  Emitter e;
  e.center = Vec3f(peak.x() + 0.01f, peak.y(), peak.z() + 0.05f);
  e.velocity = Vec3f(0, 0, -0.6f);
  e.radius = nozzle_radius;
  e.max_particles = max_particles;
  s.emitters.push_back(e);
  s.friction = 0.3f;
  return s.validate();
}

void set_realtime_pbf(FluidSettings& f) {
  f.solver = SolverKind::Pbf;
  f.cfl = 4.0f;
  f.max_time_step = 1.0f / 240.0f;
  f.max_iterations = 4;
  f.relaxation = 1.2f;
  f.pairs_at_prediction = false;
}

}  // namespace hemo::apps
