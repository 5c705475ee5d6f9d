#pragma once
/// Blood + tissue: the SPH solver, the collision detector that reuses its grid, the contact
/// response and emitters, stepped together. The host moves the tissue (any soft-body model) and
/// hands over vertex positions; Hemo keeps blood out of it.
#include <memory>
#include <vector>

#include "hemo/boundary.hpp"
#include "hemo/collision.hpp"
#include "hemo/particles.hpp"
#include "hemo/sph.hpp"
#include "hemo/surface.hpp"

namespace hemo {

/// Adds a disc of particles perpendicular to `velocity` at `center` each time the flow has moved
/// one particle spacing: a nozzle pouring blood.
struct Emitter {
  Vec3f center{0, 0, 0};        ///< m
  Vec3f velocity{0, 0, -0.5f};  ///< m/s, also the outflow direction
  float radius = 0.005f;        ///< disc radius (m)
  double start = 0.0, stop = 1e30;  ///< active time window (s)
  std::size_t max_particles = 100000;  ///< emitting stops at this many particles in the set
};

struct SimulationSettings {
  FluidSettings fluid;
  DetectorKind detector = DetectorKind::Reused;
  float friction = 0.2f;     ///< blood-tissue Coulomb coefficient
  float restitution = 0.0f;  ///< blood-tissue normal restitution
  bool two_way_coupling = false;  ///< accumulate contact impulses on tissue vertices
  /// Limits the step so tissue vertices move at most this many particle radii per step (the
  /// continuous test is exact at any speed; smaller motion gives better response).
  float max_tissue_motion = 1.0f;
  /// The tissue is also an SPH boundary (Akinci samples): it contributes to density and pressure
  /// and its friction follows its motion. The collision response stays as the guarantee.
  /// Off by default: the dam break and tilted plate validate with DFSPH, but a tank at rest does
  /// not settle within the goals yet (`hemo validate`).
  bool tissue_boundary = false;
  std::vector<Emitter> emitters;
  Status validate() const;
};

struct SimulationStepStats {
  StepStats fluid;
  DetectStats detect;
  ResponseStats response;
  std::size_t contacts = 0;
  std::size_t emitted = 0;
  double emit_ms = 0, detect_ms = 0, response_ms = 0;
  int steps = 0;
  double total_ms() const { return fluid.total_ms() + emit_ms + detect_ms + response_ms; }
  /// Adds another step's figures (sums; max for max_speed; last dt).
  void accumulate(const SimulationStepStats& o);
};

class Simulation {
 public:
  /// settings must pass validate(); the tissue starts empty (set_mesh on tissue()).
  explicit Simulation(const SimulationSettings& settings);

  ParticleSet& particles() { return particles_; }
  const ParticleSet& particles() const { return particles_; }
  TissueSurface& tissue() { return tissue_; }
  const TissueSurface& tissue() const { return tissue_; }
  const FluidSolver& solver() const { return *solver_; }
  const BoundarySamples& boundary() const { return boundary_; }
  const std::vector<Contact>& contacts() const { return contacts_; }
  double time() const { return time_; }

  /// One step of length min(stable, max_dt), with the tissue moving from its previous to its
  /// current positions during it (call tissue().set_positions before, for a moving tissue).
  /// max_dt must be positive and finite (else an error, nothing changed).
  Status step(float max_dt, SimulationStepStats& stats);

  /// Advances one host frame of length frame_dt: the tissue moves linearly from its current
  /// positions to `target` (same vertex count) over the frame, split over as many steps as
  /// stability needs. `target` empty: the tissue stays still. A frame that would need more than
  /// kMaxStepsPerFrame steps is refused with a message: a target vertex far from where it was
  /// (before the frame's first step, nothing changed), or a fluid whose stable step collapsed
  /// (before the step that found it).
  Status advance(double frame_dt, std::span<const Vec3f> target, SimulationStepStats& total);
  static constexpr double kMaxStepsPerFrame = 1e6;

 private:
  void emit(SimulationStepStats& stats);
  /// tissue_at_end: the tissue already holds the step's end positions (step(), not advance()).
  Status begin_step(SimulationStepStats& stats, float& stable_dt, bool tissue_at_end);
  Status finish_step(float dt, SimulationStepStats& stats);
  SimulationSettings settings_;
  std::unique_ptr<FluidSolver> solver_;
  BoundarySamples boundary_;
  bool boundary_bound_ = false;
  float last_dt_ = 0.0f;
  StepLimit stable_limit_ = StepLimit::MaxTimeStep;  // the bound of begin_step's stable dt
  ParticleSet particles_;
  TissueSurface tissue_;
  std::unique_ptr<CollisionDetector> detector_;
  std::vector<Contact> contacts_;
  std::vector<double> emit_clock_;
  std::vector<Vec3f> frame_start_, substep_;
  double time_ = 0.0;
};

}  // namespace hemo
