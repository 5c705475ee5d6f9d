#pragma once
/// Blood-tissue collision detection (Shi, Chen & Liao 2020, extended to exact continuous
/// contacts) and response.
///
/// A particle is a sphere of radius r moving linearly from its start to its end position over the
/// step; a triangle moves linearly from its previous to its current vertex positions. The pair is
/// in contact when their distance is <= r at some time of the step: this covers a particle ending
/// within r, a fast particle crossing a triangle, and a moving triangle sweeping over a particle.
/// All detectors run the same exact test on their candidate pairs, so the conservative ones
/// (reused, standalone, brute) return identical contact sets.
#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>

#include "hemo/grid.hpp"
#include "hemo/status.hpp"
#include "hemo/surface.hpp"
#include "hemo/types.hpp"

namespace hemo {

struct Contact {
  std::uint32_t particle = 0;  ///< the caller's particle index (grid.order() applied)
  std::uint32_t triangle = 0;
  float distance = 0.0f;       ///< from the particle's end position to the triangle at the end (m)
  /// Fraction of the step in [0, 1]: 0 = already within r at the start; 1 = came from farther
  /// than r and ends within r (then `direction` is taken at the start of the step); otherwise the
  /// earliest time of contact found by the continuous search (crossing, swept by the tissue).
  float time = 0.0f;
  Vec3f bary{1, 0, 0};         ///< triangle point touched (at `time`; at the end when time = 1)
  Vec3f direction{0, 0, 0};    ///< unit, from the triangle towards the side the particle came from; 0 if touching
};

enum class DetectorKind {
  Reused,      ///< triangles located in the SPH neighbour-search grid (default)
  Paper,       ///< the paper's literal localisation: cells of the triangle's vertices only
  Standalone,  ///< its own grid per call: bins particles and triangles (the paper's baseline)
  Brute,       ///< every particle against every triangle: the oracle
};
std::string_view detector_name(DetectorKind kind);
std::optional<DetectorKind> parse_detector(std::string_view name);

/// Start and end positions of the particles in the grid's sorted order (index s is the grid's
/// sorted particle s). In the solver the particle set is already in that order.
struct ParticlePaths {
  const float *x0 = nullptr, *y0 = nullptr, *z0 = nullptr;  ///< start of step (m)
  const float *x1 = nullptr, *y1 = nullptr, *z1 = nullptr;  ///< end of step (m)
  std::size_t count = 0;
};

struct DetectSettings {
  float radius = 0.001f;        ///< particle radius r (m)
  /// Upper bound of |end - start| over all particles (m); negative = computed by the detector,
  /// which then also rejects paths that are not finite (a NaN, an infinity, or ends so far apart
  /// that their distance overflows). A bound given here is trusted: the paths are not read for it.
  float max_displacement = -1.0f;
  /// Absolute tolerance of the continuous test (m): a pair whose closest approach is within
  /// r + tolerance may be reported. 0 = 1e-4 r.
  double tolerance = 0.0;
  int threads = 0;              ///< OpenMP threads, 0 = default
};

struct DetectStats {
  double prepare_ms = 0;       ///< per-triangle data, displacement bound
  double search_ms = 0;        ///< own binning (standalone), cell traversal and exact tests
  double sort_ms = 0;          ///< merging and sorting the contact records
  std::size_t candidates = 0;  ///< pairs that passed the cheap reject and got the exact test
  std::size_t contacts = 0;
  std::size_t skipped_degenerate = 0;
  std::size_t capped = 0;      ///< exact tests that hit their evaluation cap (reported as contacts)
  double total_ms() const { return prepare_ms + search_ms + sort_ms; }
};

class CollisionDetector {
 public:
  virtual ~CollisionDetector() = default;
  virtual DetectorKind kind() const = 0;
  /// grid: the neighbour-search grid over these particles, built on their start or end
  /// positions. `contacts` is replaced by this call's contacts, sorted by particle, then
  /// triangle (a reused vector keeps its storage); on an error it is left empty.
  virtual Status detect(const UniformGrid& grid, const ParticlePaths& paths,
                        const TissueSurface& surface, const DetectSettings& settings,
                        std::vector<Contact>& contacts, DetectStats& stats) = 0;
};

std::unique_ptr<CollisionDetector> make_detector(DetectorKind kind);

/// The paper's grid cell length: the mean of h and the mean triangle bounding-box size (the
/// mean of its three extents). The `paper` detector expects the grid built with it.
float paper_cell_size(float support, const TissueSurface& surface);

// ---- response ----

struct ResponseSettings {
  float radius = 0.001f;       ///< particle radius r (m)
  float restitution = 0.0f;    ///< normal velocity kept, relative to the surface, 0..1
  float friction = 0.2f;       ///< Coulomb coefficient on the tangential relative velocity
  float dt = 0.0f;             ///< step length (s), for the surface's velocity
  int iterations = 4;          ///< Gauss-Seidel passes over a particle's contacts
  bool accumulate_impulses = false;  ///< two-way coupling: impulses onto the tissue's vertices
};

struct ResponseStats {
  std::size_t particles_moved = 0;
  std::size_t unresolved = 0;  ///< particles still violating a contact after the iterations
  /// Particles touching still triangles only whose projected position failed the side check
  /// (crossed a touched face, or farther than r from its path): put back at their start.
  std::size_t returned_to_start = 0;
  /// Contacts whose particle or triangle index lies outside the particle set or the surface, or
  /// that break the order by particle: when any is found, nothing is resolved (a caller's own or
  /// stale contact list; the detectors' are always valid).
  std::size_t invalid_contacts = 0;
};

/// Moves each contacting particle out to distance r on the side it came from and removes its
/// approaching normal velocity relative to the moving surface, with friction. Several contacts of
/// one particle are satisfied together (plane constraints, iterated), so resolving one cannot push
/// it through another. `contacts` sorted by particle (as detectors return them); particle indices
/// refer to `particles` (positions and velocities are updated; masses are read for impulses).
/// A list with an index out of range or out of order is not resolved at all: counted in
/// ResponseStats::invalid_contacts.
class ParticleSet;
ResponseStats resolve_contacts(ParticleSet& particles, TissueSurface& surface,
                               const std::vector<Contact>& contacts, const ResponseSettings& settings);

// ---- inside test (independent of the detectors) ----

/// For a closed surface: the number of points inside (and 1 per point inside in `inside`), by ray
/// parity along +x, +y and +z, the majority of the three, each ray counting a hit on an edge or a
/// vertex as if the point were moved by an infinitesimal (so once where the surface crosses the
/// ray), accelerated by a 2D grid of triangles per axis; independent of the collision detectors. A
/// point on the surface itself may count either way; a far or non-finite one is outside.
std::size_t count_inside(const TissueSurface& surface, const float* x, const float* y,
                         const float* z, std::size_t n, std::vector<std::uint8_t>* inside = nullptr);

}  // namespace hemo
