// The README's embedding example, built with the tests so it stays true.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <hemo/hemo.hpp>

// An open box (floor and four walls) of quads at most `tile` wide, appended to m.
void add_tray(hemo::SurfaceMesh& m, const hemo::Vec3f& lo, const hemo::Vec3f& hi, float tile) {
  auto face = [&](hemo::Vec3f o, hemo::Vec3f u, hemo::Vec3f v) {
    const int nu = int(u.norm() / tile) + 1, nv = int(v.norm() / tile) + 1;
    const auto first = static_cast<std::uint32_t>(m.vertices.size());
    for (int j = 0; j <= nv; ++j)
      for (int i = 0; i <= nu; ++i) m.vertices.push_back(o + u * (float(i) / nu) + v * (float(j) / nv));
    for (int j = 0; j < nv; ++j)
      for (int i = 0; i < nu; ++i) {
        const std::uint32_t a = first + j * (nu + 1) + i, b = a + 1, c = a + nu + 2, d = a + nu + 1;
        m.triangles.push_back({a, b, c});
        m.triangles.push_back({a, c, d});
      }
  };
  const hemo::Vec3f ex(hi.x() - lo.x(), 0, 0), ey(0, hi.y() - lo.y(), 0), ez(0, 0, hi.z() - lo.z());
  face(lo, ex, ey), face(lo, ey, ez), face(lo + ex, ez, ey), face(lo, ez, ex), face(lo + ey, ex, ez);
}

int main(int argc, char** argv) {
  const char* mesh = argc > 1 ? argv[1] : "liver.stl";
  const int frames = argc > 2 ? std::atoi(argv[2]) : 6;
  hemo::SimulationSettings settings;             // blood: 1060 kg/m^3, 3.5 mPa s
  settings.fluid.particle_radius = 0.002f;       // m
  settings.fluid.solver = hemo::SolverKind::Dfsph;  // implicit: ~2 ms steps, where WCSPH needs ~0.1 ms
  settings.fluid.cfl = 2.0f;
  settings.tissue_boundary = true;               // the tissue pushes back (SPH boundary samples)
  settings.fluid.domain.enabled = true;
  settings.fluid.domain.box = {{-0.15f, -0.05f, 0.0f}, {0.05f, 0.2f, 0.3f}};
  settings.emitters.push_back({{-0.05f, 0.08f, 0.25f}, {0, 0, -0.6f}, 0.008f});
  if (auto s = settings.validate(); !s) { std::puts(s.message().c_str()); return 1; }
  hemo::Simulation sim(settings);
  hemo::SurfaceMesh liver;                       // or your own vertices/triangles
  if (auto s = hemo::load_mesh(mesh, liver, {0.001f}); !s) { std::puts(s.message().c_str()); return 1; }
  // Blood must land on tissue: the domain box is a last guard, not an SPH boundary, and blood
  // resting on its walls alone blew up at CFL 2 (DFSPH, at 1.74 s here). A tray under the liver:
  hemo::SurfaceMesh tissue = liver;
  add_tray(tissue, {-0.148f, -0.048f, 0.002f}, {0.048f, 0.198f, 0.06f}, 0.02f);
  if (auto s = sim.tissue().set_mesh(tissue); !s) return 1;
  std::vector<hemo::Vec3f> pose = tissue.vertices;
  hemo::SimulationStepStats stats;               // summed over the frames
  for (int frame = 0; frame < frames; ++frame) {  // your soft-body model moves `pose` each frame
    if (auto s = sim.advance(1.0 / 60, pose, stats); !s) { std::puts(s.message().c_str()); return 1; }
  }
  std::printf("%zu blood particles after %.2f s in %d steps (%.2f ms each)\n", sim.particles().size(), sim.time(),
              stats.steps, stats.total_ms() / stats.steps);
  return sim.particles().empty() || stats.fluid.removed_non_finite > 0 ? 1 : 0;
}
