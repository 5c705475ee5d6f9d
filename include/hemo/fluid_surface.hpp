#pragma once
/// The blood's surface as a triangle mesh, for pictures (ParaView, rendered images).
///
/// The particles are binned in a uniform grid of cell length R (the same grid class as the
/// neighbour search). Each cell near blood holds a block of lattice nodes, and each node gets the
/// distance-like field of Zhu & Bridson (2005):
///   phi(p) = |p - xbar(p)| - r,  xbar = sum_j k_j x_j / sum_j k_j,  k_j = (1 - |p - x_j|^2 / R^2)^3,
/// negative inside the blood, so that an isolated particle shows as a sphere of radius r and a
/// bulk as a surface near its outer particles (a lattice ball of 901 particles: 0.7 r inside to
/// 0.15 r outside the outermost, enclosing 95% of their volume n d^3). The zero set is extracted by surface
/// nets (one vertex per lattice cube the surface crosses, at the mean of its edge crossings; one
/// quad per crossed lattice edge): closed, welded, outward-oriented triangles.
#include <cstddef>

#include "hemo/particles.hpp"
#include "hemo/status.hpp"
#include "hemo/surface.hpp"

namespace hemo {

struct FluidSurfaceSettings {
  float particle_radius = 0.001f;  ///< r (m): the radius of an isolated particle's sphere
  float support = 0.0f;            ///< R (m) of the weights; 0 = 4 r
  /// Lattice spacing (m), rounded so R is a whole multiple; 0 = r. A lone particle's sphere needs
  /// a finer one to come out at radius r (at r it is ~0.6 r; at r / 8 within 10%).
  float node_spacing = 0.0f;
  int threads = 0;                 ///< OpenMP threads, 0 = default
  Status validate() const;
};

struct FluidSurfaceStats {
  std::size_t nodes = 0;      ///< lattice nodes evaluated
  std::size_t vertices = 0;
  std::size_t triangles = 0;
  double ms = 0.0;
};

/// Surface of n particles (positions in three arrays) into `out` (replaced). No particles: an
/// empty mesh. Fails with a message for bad settings or positions the grid cannot hold
/// (non-finite, or spread over too many cells).
Status reconstruct_fluid_surface(const float* x, const float* y, const float* z, std::size_t n,
                                 const FluidSurfaceSettings& settings, SurfaceMesh& out,
                                 FluidSurfaceStats* stats = nullptr);
/// The same for a particle set's positions (e.g. Simulation::particles() after a frame).
Status reconstruct_fluid_surface(const ParticleSet& particles, const FluidSurfaceSettings& settings,
                                 SurfaceMesh& out, FluidSurfaceStats* stats = nullptr);

}  // namespace hemo
