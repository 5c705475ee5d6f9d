#include "hemo/simulation.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace hemo {

Status SimulationSettings::validate() const {
  if (Status s = fluid.validate(); !s) return s;
  if (!(friction >= 0.0f && friction < 100.0f)) return Status::error("simulation setting 'friction' must be in 0..100");
  if (!(restitution >= 0.0f && restitution <= 1.0f))
    return Status::error("simulation setting 'restitution' must be in 0..1");
  if (!(max_tissue_motion > 0.0f && max_tissue_motion <= 100.0f))
    return Status::error("simulation setting 'max_tissue_motion' must be in (0, 100] particle radii");
  for (std::size_t k = 0; k < emitters.size(); ++k) {
    const Emitter& e = emitters[k];
    if (!e.center.allFinite() || !e.velocity.allFinite() || !(e.velocity.norm() > 1e-4f) || e.velocity.norm() > 1e3f)
      return Status::error("emitter " + std::to_string(k) + ": center must be finite and speed in 1e-4..1e3 m/s");
    if (!(e.radius >= 0.5f * fluid.spacing() && e.radius < 10.0f))
      return Status::error("emitter " + std::to_string(k) + ": radius must be at least half a particle spacing and below 10 m");
    // Blood born outside the walls is clamped onto them at once (a scene with the nozzle 80 m
    // off ran on with particles at 177 m/s), and outside the kill box it is removed unseen.
    auto where = [&] {
      std::string w = "(";  // appended piecewise: GCC 12 warns (-Wrestrict) on "(" + std::string
      for (int a = 0; a < 3; ++a) w.append(std::to_string(e.center[a])).append(a < 2 ? ", " : ")");
      return w;
    };
    if (fluid.domain.enabled) {
      if (!fluid.domain.box.contains(e.center))
        return Status::error("emitter " + std::to_string(k) + ": center " + where() + " lies outside the domain box");
      // Its disc too (perpendicular to the velocity w: it reaches r sqrt(1 - w_a^2) along axis a),
      // or the blood born beyond the walls is clamped onto one spot there, which no step resolves
      // (a 0.6 m nozzle in a 0.17 m domain piled 2,000 particles onto the wall).
      const Vec3f w = e.velocity.normalized();
      const Vec3f reach = e.radius * (Vec3f::Ones() - w.cwiseProduct(w)).cwiseMax(0.0f).cwiseSqrt();
      const Aabb& box = fluid.domain.box;
      if (((e.center - reach).array() < box.lo.array()).any() || ((e.center + reach).array() > box.hi.array()).any())
        return Status::error("emitter " + std::to_string(k) + ": its disc of radius " + std::to_string(e.radius) +
                             " m around " + where() + " reaches outside the domain box");
    }
    if (!fluid.kill_box.empty() && !fluid.kill_box.contains(e.center))
      return Status::error("emitter " + std::to_string(k) + ": center " + where() + " lies outside the kill box");
  }
  return {};
}

Simulation::Simulation(const SimulationSettings& settings)
    : settings_(settings), solver_(FluidSolver::create(settings.fluid)), detector_(make_detector(settings.detector)),
      emit_clock_(settings.emitters.size(), 0.0) {
  tissue_.set_threads(settings.fluid.threads);
}

void SimulationStepStats::accumulate(const SimulationStepStats& o) {
  fluid.dt = o.fluid.dt;
  fluid.max_speed = std::max(fluid.max_speed, o.fluid.max_speed);
  fluid.removed_out_of_domain += o.fluid.removed_out_of_domain;
  fluid.removed_non_finite += o.fluid.removed_non_finite;
  fluid.grid_ms += o.fluid.grid_ms;
  fluid.neighbor_ms += o.fluid.neighbor_ms;
  fluid.density_ms += o.fluid.density_ms;
  fluid.force_ms += o.fluid.force_ms;
  fluid.integrate_ms += o.fluid.integrate_ms;
  fluid.pressure_ms += o.fluid.pressure_ms;
  fluid.pressure_iterations += o.fluid.pressure_iterations;
  fluid.divergence_iterations += o.fluid.divergence_iterations;
  fluid.gauss_seidel_rescues += o.fluid.gauss_seidel_rescues;
  fluid.divergence_runaways += o.fluid.divergence_runaways;
  fluid.projection_rescues += o.fluid.projection_rescues;
  fluid.pair_relistings += o.fluid.pair_relistings;
  for (int k = 0; k < kStepLimits; ++k) fluid.limited_by[k] += o.fluid.limited_by[k];
  fluid.density_error = std::max(fluid.density_error, o.fluid.density_error);
  fluid.max_compression = std::max(fluid.max_compression, o.fluid.max_compression);
  fluid.divergence_error = std::max(fluid.divergence_error, o.fluid.divergence_error);
  fluid.boundary.ms += o.fluid.boundary.ms;
  fluid.boundary.samples = o.fluid.boundary.samples;
  fluid.boundary.binned = std::max(fluid.boundary.binned, o.fluid.boundary.binned);
  fluid.boundary.active = std::max(fluid.boundary.active, o.fluid.boundary.active);
  fluid.boundary.volumes_computed += o.fluid.boundary.volumes_computed;
  fluid.boundary.volumes_scaled += o.fluid.boundary.volumes_scaled;
  fluid.boundary.volumes_kept += o.fluid.boundary.volumes_kept;
  fluid.boundary.binnings_reused += o.fluid.boundary.binnings_reused;
  detect.prepare_ms += o.detect.prepare_ms;
  detect.search_ms += o.detect.search_ms;
  detect.sort_ms += o.detect.sort_ms;
  detect.candidates += o.detect.candidates;
  detect.contacts += o.detect.contacts;
  detect.capped += o.detect.capped;
  detect.skipped_degenerate = o.detect.skipped_degenerate;
  response.particles_moved += o.response.particles_moved;
  response.unresolved += o.response.unresolved;
  response.returned_to_start += o.response.returned_to_start;
  contacts += o.contacts;
  emitted += o.emitted;
  emit_ms += o.emit_ms;
  detect_ms += o.detect_ms;
  response_ms += o.response_ms;
  steps += o.steps;
}

void Simulation::emit(SimulationStepStats& stats) {
  const double t0 = omp_get_wtime();
  const float d = settings_.fluid.spacing();
  for (std::size_t k = 0; k < settings_.emitters.size(); ++k) {
    const Emitter& e = settings_.emitters[k];
    if (time_ < e.start || time_ > e.stop) continue;
    const double period = d / e.velocity.norm();
    if (emit_clock_[k] < period) continue;
    emit_clock_[k] -= period;
    // The disc was due emit_clock_ ago: it starts that far downstream, so discs stay one spacing
    // apart whatever the step length (placing it at the nozzle packed them up to dt * speed too
    // close, a compression the implicit solver then blew apart).
    const Vec3f origin = e.center + static_cast<float>(emit_clock_[k]) * e.velocity;
    // A disc of particles on a square lattice in the plane perpendicular to the velocity.
    const Vec3f w = e.velocity.normalized();
    const Vec3f u = (std::abs(w.x()) < 0.9f ? Vec3f::UnitX() : Vec3f::UnitY()).cross(w).normalized();
    const Vec3f v = w.cross(u);
    const int n = static_cast<int>(e.radius / d);
    const double rows2 = static_cast<double>(e.radius / d) * (e.radius / d);
    for (int j = -n; j <= n && particles_.size() < e.max_particles; ++j) {
      // Only the lattice points near the row's chord are tested (a wide nozzle of fine particles
      // has ~1e11 points in its square; the disc's own test below decides, as before).
      const int m = std::min(n, static_cast<int>(std::sqrt(std::max(0.0, rows2 - double(j) * j))) + 2);
      for (int i = -m; i <= m; ++i) {
        if (particles_.size() >= e.max_particles) break;
        if (float(double(i) * i + double(j) * j) * d * d > e.radius * e.radius) continue;  // (i * i overflows an int)
        particles_.add(origin + d * (i * u + j * v), e.velocity, settings_.fluid.particle_mass());
        ++stats.emitted;
      }
    }
  }
  stats.emit_ms += 1e3 * (omp_get_wtime() - t0);
}

Status Simulation::begin_step(SimulationStepStats& stats, float& stable_dt, bool tissue_at_end) {
  emit(stats);
  // The paper's method sizes the NNPS grid itself from the triangles (mean of h and the mean
  // triangle box size); the other detectors use cell = h.
  if (settings_.detector == DetectorKind::Paper && tissue_.triangle_count() > 0)
    solver_->set_grid_cell_size(paper_cell_size(settings_.fluid.support(), tissue_));
  // Boundary samples at the tissue's start-of-step shape, moving as in the last step until
  // finish_step knows this step's motion.
  boundary_bound_ = settings_.tissue_boundary && tissue_.triangle_count() > 0;
  if (boundary_bound_) {
    boundary_.place(tissue_, settings_.fluid.effective_boundary_spacing(), last_dt_, tissue_at_end);
  }
  if (Status s = solver_->compute_forces(particles_, stats.fluid, boundary_bound_ ? &boundary_ : nullptr); !s)
    return s;
  stable_dt = solver_->stable_time_step(particles_, stable_limit_);
  return {};
}

Status Simulation::finish_step(float dt, SimulationStepStats& stats) {
  if (boundary_bound_) boundary_.set_velocities(tissue_, dt);
  solver_->integrate(particles_, dt, stats.fluid);
  last_dt_ = dt;
  const double t0 = omp_get_wtime();
  contacts_.clear();
  if (tissue_.triangle_count() > 0 && !particles_.empty()) {
    const ParticleSet& ps = particles_;
    const ParticlePaths paths{ps.data(Field::PrevX), ps.data(Field::PrevY), ps.data(Field::PrevZ),
                              ps.data(Field::X),     ps.data(Field::Y),     ps.data(Field::Z), ps.size()};
    DetectSettings ds;
    ds.radius = settings_.fluid.particle_radius;
    ds.threads = settings_.fluid.threads;
    // The grid of compute_forces binned the start positions of exactly these particles, in order.
    if (Status s = detector_->detect(solver_->grid(), paths, tissue_, ds, contacts_, stats.detect); !s) return s;
  }
  const double t1 = omp_get_wtime();
  if (!contacts_.empty()) {
    ResponseSettings rs;
    rs.radius = settings_.fluid.particle_radius;
    rs.friction = settings_.friction;
    rs.restitution = settings_.restitution;
    rs.dt = dt;
    rs.accumulate_impulses = settings_.two_way_coupling;
    const ResponseStats r = resolve_contacts(particles_, tissue_, contacts_, rs);
    if (r.invalid_contacts > 0)  // the detector's own list: a fault of the library, not the input
      return Status::error("collision response: " + std::to_string(r.invalid_contacts) +
                           " of the detector's contacts name no particle or triangle, or are out of order");
    stats.response.particles_moved += r.particles_moved;
    stats.response.unresolved += r.unresolved;
    stats.response.returned_to_start += r.returned_to_start;
  }
  stats.contacts += contacts_.size();
  stats.detect_ms += 1e3 * (t1 - t0);
  stats.response_ms += 1e3 * (omp_get_wtime() - t1);
  solver_->remove_flagged_particles(particles_);
  stats.fluid.dt = dt;
  stats.steps += 1;
  time_ += dt;
  for (double& c : emit_clock_) c += dt;
  return {};
}

Status Simulation::step(float max_dt, SimulationStepStats& stats) {
  if (Status s = check_step_length("step", max_dt); !s) return s;
  float stable = 0.0f;
  if (Status s = begin_step(stats, stable, true); !s) return s;
  stats.fluid.limited_by[static_cast<int>(max_dt < stable ? StepLimit::Caller : stable_limit_)] += 1;
  return finish_step(std::min(max_dt, stable), stats);
}

Status Simulation::advance(double frame_dt, std::span<const Vec3f> target, SimulationStepStats& total) {
  if (!(frame_dt > 0.0) || !std::isfinite(frame_dt)) return Status::error("advance: frame_dt must be positive and finite");
  const bool moving = !target.empty();
  if (moving && target.size() != tissue_.vertices().size())
    return Status::error("advance: " + std::to_string(target.size()) + " target positions for " +
                         std::to_string(tissue_.vertices().size()) + " tissue vertices");
  frame_start_.assign(tissue_.vertices().begin(), tissue_.vertices().end());
  float max_motion = 0.0f;
  std::size_t fastest = 0;
  for (std::size_t v = 0; moving && v < target.size(); ++v) {
    if (!target[v].allFinite()) return Status::error("advance: target position " + std::to_string(v) + " is not finite");
    if (const float d = (target[v] - frame_start_[v]).norm(); d > max_motion) max_motion = d, fastest = v;
  }
  // In double for the check below: a vertex handed over 1e20 m away has a float norm of infinity.
  const double farthest = moving ? (target[fastest] - frame_start_[fastest]).cast<double>().norm() : 0.0;
  const float limit = settings_.max_tissue_motion * settings_.fluid.particle_radius;
  // A frame that needs more steps than kMaxStepsPerFrame comes from input no simulation can use
  // (a vertex handed over kilometres from where it was, a blown-up particle): refused, where
  // stepping it would not end in any useful time.
  if (farthest > kMaxStepsPerFrame * static_cast<double>(limit)) {
    std::ostringstream msg;
    msg << "advance: tissue vertex " << fastest << " moves " << farthest << " m in this frame; at most "
        << settings_.max_tissue_motion << " particle radii (" << limit << " m) per step that would take "
        << std::ceil(farthest / limit) << " steps (the limit is " << kMaxStepsPerFrame
        << "): check the positions handed over";
    return Status::error(msg.str());
  }
  // The tissue's bound on a step (none for a still tissue).
  const double tissue_dt = max_motion > 0.0f ? frame_dt * limit / max_motion : std::numeric_limits<double>::infinity();
  if (tissue_.triangle_count() > 0) (void)tissue_.set_positions(frame_start_);  // previous = current
  double t = 0.0;
  while (t < frame_dt * (1.0 - 1e-9)) {
    SimulationStepStats st;
    float stable = 0.0f;
    if (Status s = begin_step(st, stable, false); !s) return s;
    // The rest of the frame in equal steps no longer than the stable one: a sliver of a step at
    // the frame's end would ask the implicit solver to undo the residual compression in
    // microseconds (velocities of tens of m/s).
    const double left = frame_dt - t;
    const double longest = std::min(tissue_dt, static_cast<double>(stable));
    const double pieces = std::max(1.0, std::ceil(left / longest - 1e-9));
    if (!(pieces <= kMaxStepsPerFrame)) {  // the tissue's bound was checked above: the fluid's
      std::ostringstream msg;
      msg << "advance: the fluid's stable step is " << stable << " s (set by " << step_limit_name(stable_limit_)
          << "), so the rest of this frame (" << left << " s) would take " << pieces << " steps (the limit is "
          << kMaxStepsPerFrame << ")";
      return Status::error(msg.str());
    }
    const double dt = left / pieces;
    // The bound that set `longest` (the frame's split into equal steps follows from it), or the
    // caller's frame if the whole frame is shorter than that bound.
    const StepLimit bound = t == 0.0 && pieces == 1.0 && left < longest * (1.0 - 1e-6) ? StepLimit::Caller
                            : tissue_dt < stable                        ? StepLimit::Tissue
                                                                        : stable_limit_;
    st.fluid.limited_by[static_cast<int>(bound)] += 1;
    if (max_motion > 0.0f) {  // a target equal to the frame's start moves nothing
      // The tissue moves linearly from its position at t to its position at t + dt.
      const float a = static_cast<float>(std::min(1.0, (t + dt) / frame_dt));
      substep_.resize(target.size());
      for (std::size_t v = 0; v < target.size(); ++v) substep_[v] = frame_start_[v] + a * (target[v] - frame_start_[v]);
      if (Status s = tissue_.set_positions(substep_); !s) return s;
    }
    if (Status s = finish_step(static_cast<float>(dt), st); !s) return s;
    total.accumulate(st);
    t += dt;
  }
  return {};
}

}  // namespace hemo
