// The README's embedding example, built with the tests so it stays true.
#include <cstdio>
#include <hemo/hemo.hpp>

int main(int argc, char** argv) {
  const char* mesh = argc > 1 ? argv[1] : "liver.stl";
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
  if (auto s = sim.tissue().set_mesh(liver); !s) return 1;
  std::vector<hemo::Vec3f> pose = liver.vertices;
  hemo::SimulationStepStats stats;               // summed over the frames
  for (int frame = 0; frame < 6; ++frame) {      // your soft-body model moves `pose` each frame
    if (auto s = sim.advance(1.0 / 60, pose, stats); !s) { std::puts(s.message().c_str()); return 1; }
  }
  std::printf("%zu blood particles after %.2f s in %d steps (%.2f ms each)\n", sim.particles().size(), sim.time(),
              stats.steps, stats.total_ms() / stats.steps);
  return sim.particles().empty() ? 1 : 0;
}
