// `hemo run SCENE.json`: a scene file stepped in host frames, written as ParaView frames (blood
// and tissue), with a summary; a particle inside a closed tissue part at any frame is a failure.
#include <omp.h>

#include <fstream>
#include <ostream>

#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "hemo/fluid_surface.hpp"
#include "hemo/io.hpp"
#include "render.hpp"
#include "scene_file.hpp"
#include "step_report.hpp"
#include "workloads.hpp"

namespace hemo::apps {
namespace {

int fail(std::ostream& err, const std::string& what, int code) {
  err << "hemo run: " << what << "\n";
  return code;
}

/// The closed parts, each as its own surface for the inside test (ray parity).
struct InsideCheck {
  std::vector<std::size_t> part;           // index into the scene's parts
  std::vector<std::size_t> first_vertex;   // of the part in the combined surface
  std::vector<TissueSurface> surface;
  std::vector<std::size_t> worst;          // most particles inside at one frame
  std::vector<Vec3f> slice;
  double t = 0.0;  // the time the parts' meshes are those of

  /// The closed parts at time t (again after a cut; the worst counts are kept by part).
  void setup(const SceneFile& sc, double time) {
    t = time;
    std::vector<std::size_t> worst_by_part(sc.tissue.size(), 0);
    for (std::size_t c = 0; c < part.size(); ++c) worst_by_part[part[c]] = worst[c];
    part.clear(), first_vertex.clear(), surface.clear(), worst.clear();
    std::size_t v0 = 0;
    for (std::size_t k = 0; k < sc.tissue.size(); ++k) {
      const SurfaceMesh& m = sc.tissue[k].mesh_at(t);
      if (sc.tissue[k].closed_at(t)) {
        part.push_back(k);
        first_vertex.push_back(v0);
        surface.emplace_back();
        (void)surface.back().set_mesh(m);
        worst.push_back(worst_by_part[k]);
      }
      v0 += m.vertices.size();
    }
  }
  /// Counts at the tissue's current positions; returns the frame's total.
  std::size_t count(const SceneFile& sc, std::span<const Vec3f> vertices, const ParticleSet& ps) {
    std::size_t total = 0;
    for (std::size_t c = 0; c < part.size(); ++c) {
      const std::size_t nv = sc.tissue[part[c]].mesh_at(t).vertices.size();
      slice.assign(vertices.begin() + first_vertex[c], vertices.begin() + first_vertex[c] + nv);
      (void)surface[c].set_positions(slice);
      const std::size_t n = count_inside(surface[c], ps.data(Field::X), ps.data(Field::Y), ps.data(Field::Z), ps.size());
      worst[c] = std::max(worst[c], n);
      total += n;
    }
    return total;
  }
};

/// The camera and parts of a run's pictures: one camera for the whole run, framing the fluid's
/// domain (else the tissue and blood at the start), up against gravity.
struct Pictures {
  Camera camera;
  std::vector<PicturePart> parts;
  void setup(const SceneFile& sc, const Simulation& sim, double t) {
    Aabb box = sc.settings.fluid.domain.enabled ? sc.settings.fluid.domain.box : Aabb{};
    if (!sc.settings.fluid.domain.enabled) {
      for (const Vec3f& v : sim.tissue().vertices()) box.extend(v);
      const ParticleSet& ps = sim.particles();
      for (std::size_t i = 0; i < ps.size(); ++i) box.extend(Vec3f(ps.data(Field::X)[i], ps.data(Field::Y)[i], ps.data(Field::Z)[i]));
      for (const Emitter& e : sc.settings.emitters) box.extend(e.center);
    }
    const Vec3f g = sc.settings.fluid.gravity;
    camera = camera_for_box(box, g.norm() > 0.0f ? Vec3f(-g) : Vec3f(0, 0, 1), sc.camera.width, sc.camera.height,
                            sc.camera.fov_degrees);
    if (sc.camera.given) camera.eye = sc.camera.eye, camera.target = sc.camera.target, camera.up = sc.camera.up;
    set_parts(sc, t);
  }
  /// The parts' triangle ranges at time t (again after a cut).
  void set_parts(const SceneFile& sc, double t) {
    parts.clear();
    std::size_t first = 0;
    for (const TissuePart& p : sc.tissue) {
      const SurfaceMesh& m = p.mesh_at(t);
      Aabb b;
      for (const Vec3f& v : m.vertices) b.extend(v);
      parts.push_back(PicturePart{first, m.triangles.size(), p.closed_at(t), 0.5f * (b.lo + b.hi)});
      first += m.triangles.size();
    }
  }
};

}  // namespace

int run_scene_command(const RunOptions& o, std::ostream& out, std::ostream& err) {
  SceneFile sc;
  if (Status s = load_scene(o.scene, sc); !s) return fail(err, s.message(), 2);
  if (o.seconds >= 0.0) sc.duration = o.seconds;
  if (o.fps > 0.0) sc.fps = o.fps;
  sc.settings.fluid.threads = o.threads;
  const std::string scene_name = std::filesystem::path(o.scene).stem().string();  // the default folder's, the pictures' caption's
  const std::filesystem::path dir =
      o.out_dir.empty() ? std::filesystem::path("out") / scene_name : std::filesystem::path(o.out_dir);
  if (Status s = prepare_output_dir(dir, o.overwrite); !s) return fail(err, s.message(), 2);
  if (Status s = write_resolved_scene(o.scene, dir / "scene.json"); !s) return fail(err, s.message(), 1);

  Simulation sim(sc.settings);
  for (const FluidBlock& b : sc.blocks) add_fluid_block(sim.particles(), sc.settings.fluid, b.lo, b.hi, b.velocity);
  const std::size_t initial = sim.particles().size();
  const bool has_tissue = !sc.tissue.empty();
  if (has_tissue) {
    if (Status s = sim.tissue().set_mesh(sc.combined_rest()); !s) return fail(err, s.message(), 2);
  }
  InsideCheck inside;
  inside.setup(sc, 0.0);
  if (const std::size_t n = inside.count(sc, sim.tissue().vertices(), sim.particles()); n > 0)
    return fail(err, "the blocks put " + std::to_string(n) + " particles inside a closed tissue part at the start", 2);

  Pictures pictures;
  if (o.images) pictures.setup(sc, sim, 0.0);
  const FluidSurfaceSettings surface_settings = picture_surface_settings(sc.settings.fluid, o.threads);
  SurfaceMesh blood_surface;
  double surface_ms = 0.0, image_ms = 0.0;
  PvdSeries blood, tissue, surface;
  const int frames = static_cast<int>(std::lround(sc.duration * sc.fps));
  SimulationStepStats total;
  std::vector<Vec3f> target;
  std::size_t frames_with_inside = 0, cuts = 0;
  double last_frame_start = 0.0;
  double sim_wall = 0.0;
  const double wall0 = omp_get_wtime();
  for (int f = 0; f <= frames; ++f) {
    if (f > 0 && sc.cut_between(last_frame_start, sim.time())) {
      // A cut: the new triangle list at the frame's start, where the tissue already is (the
      // pieces lie where the whole was; their opening then starts from here).
      const double t0 = sim.time();
      for (TissuePart& p : sc.tissue)
        if (p.is_cut(t0) && !p.is_cut(last_frame_start)) p.cut.time = t0;
      SurfaceMesh m = sc.combined_rest(t0);
      sc.tissue_positions(t0, m.vertices);
      if (Status s = sim.tissue().set_mesh(std::move(m)); !s) return fail(err, "cut: " + s.message(), 1);
      inside.setup(sc, t0);
      if (o.images) pictures.set_parts(sc, t0);
      ++cuts;
    }
    last_frame_start = sim.time();
    if (f > 0) {
      if (sc.tissue_moves()) sc.tissue_positions(f / sc.fps, target, sim.time());
      else target.clear();
      const double a = omp_get_wtime();
      if (Status s = sim.advance(1.0 / sc.fps, target, total); !s)
        return fail(err, "frame " + std::to_string(f) + " (t = " + std::to_string(sim.time()) + " s): " + s.message(), 1);
      sim_wall += omp_get_wtime() - a;
    }
    // (Frame 0 was counted before the loop: no blood may start inside.)
    if (f > 0) frames_with_inside += inside.count(sc, sim.tissue().vertices(), sim.particles()) > 0;
    char name[64];
    std::snprintf(name, sizeof name, "blood_%04d.vtp", f);
    if (Status s = write_particles_vtp(dir / name, sim.particles()); !s) return fail(err, s.message(), 1);
    blood.add(sim.time(), name);
    if (o.surface || o.images) {
      const ParticleSet& ps = sim.particles();
      FluidSurfaceStats fst;
      if (Status s = reconstruct_fluid_surface(ps, surface_settings, blood_surface, &fst); !s)
        return fail(err, s.message(), 1);
      surface_ms += fst.ms;
    }
    if (o.surface) {
      std::snprintf(name, sizeof name, "blood_surface_%04d.vtp", f);
      if (Status s = write_surface_vtp(dir / name, blood_surface.vertices, blood_surface.triangles); !s)
        return fail(err, s.message(), 1);
      surface.add(sim.time(), name);
    }
    if (o.images) {
      const double a = omp_get_wtime();
      std::snprintf(name, sizeof name, "frame_%04d.png", f);
      char caption[160];
      std::snprintf(caption, sizeof caption, "%.60s   t = %.2f s   %zu blood particles", scene_name.c_str(), sim.time(),
                    sim.particles().size());
      if (Status s = write_picture(pictures.camera, sim.tissue().vertices(), sim.tissue().triangles(), pictures.parts,
                                   blood_surface, dir / name,
                                   sc.settings.fluid.domain.enabled ? &sc.settings.fluid.domain.box : nullptr, caption); !s)
        return fail(err, s.message(), 1);
      image_ms += 1e3 * (omp_get_wtime() - a);
    }
    if (has_tissue) {
      std::snprintf(name, sizeof name, "tissue_%04d.vtp", f);
      if (Status s = write_surface_vtp(dir / name, sim.tissue().vertices(), sim.tissue().triangles()); !s)
        return fail(err, s.message(), 1);
      tissue.add(sim.time(), name);
    }
  }
  const double wall = omp_get_wtime() - wall0;
  if (Status s = blood.write(dir / "blood.pvd"); !s) return fail(err, s.message(), 1);
  if (has_tissue)
    if (Status s = tissue.write(dir / "tissue.pvd"); !s) return fail(err, s.message(), 1);
  if (o.surface)
    if (Status s = surface.write(dir / "blood_surface.pvd"); !s) return fail(err, s.message(), 1);

  const double steps = std::max(1, total.steps);
  const FluidSettings& fs = sc.settings.fluid;
  out << "Hemo run: " << o.scene << (sc.description.empty() ? "" : " (" + sc.description + ")") << "\n"
      << "  solver           " << solver_name(fs.solver) << (sc.settings.tissue_boundary ? ", tissue as SPH boundary (" : "")
      << (sc.settings.tissue_boundary ? std::string(boundary_model_name(fs.boundary_model)) + ")" : "")
      << ", detector " << detector_name(sc.settings.detector) << "\n"
      << "  particles        " << sim.particles().size() << " (blocks " << initial << ", emitted " << total.emitted
      << ", removed " << total.fluid.removed_non_finite + total.fluid.removed_out_of_domain << ")\n"
      << "  tissue           " << sim.tissue().triangle_count() << " triangles, parts " << sc.tissue.size() << " ("
      << inside.part.size() << " closed), cuts " << cuts << "\n"
      << "  steps            " << total.steps << ", dt " << 1e3 * sim.time() / steps << " ms on average; set by "
      << describe_step_limits(total.fluid.limited_by) << "\n"
      << "  simulated time   " << sim.time() << " s in " << sim_wall << " s of simulation wall time ("
      << (sim_wall > 0 ? sim.time() / sim_wall : 0.0) << "x real time; " << wall << " s with output)\n"
      << step_phases_line(total) << "  fastest particle " << total.fluid.max_speed << " m/s\n";
  if (fs.solver == SolverKind::Pbf)
    out << "  PBF              " << total.fluid.pressure_iterations / steps
        << " projections per step (cap " << fs.max_iterations << "); worst mean compression "
        << 100.0 * total.fluid.density_error << "% (tolerance " << 100.0 * fs.density_tolerance << "%), worst particle "
        << 100.0 * total.fluid.max_compression << "%; " << total.fluid.projection_rescues << " steps carried past the cap (left over five tolerances compressed); "
        << total.fluid.pair_relistings << " pair relistings in long solves\n";
  if (fs.solver == SolverKind::Dfsph)
    out << "  DFSPH            " << total.fluid.pressure_iterations / steps << " density and "
        << total.fluid.divergence_iterations / steps << " divergence iterations per step; worst mean compression "
        << 100.0 * total.fluid.density_error << "% (tolerance " << 100.0 * fs.density_tolerance << "%), worst particle "
        << 100.0 * total.fluid.max_compression << "% (predicted); "
        << total.fluid.gauss_seidel_rescues << " steps rescued by Gauss-Seidel (a particle inside the fluid over 20% compressed); "
        << total.fluid.divergence_runaways << " divergence solves undone (running away)\n";
  if (has_tissue)
    out << "  contacts         " << total.contacts / steps << " per step; the response moved a particle " << total.response.particles_moved
        << " times, put one back at its step's start " << total.response.returned_to_start << " times and left one closer than r to a surface "
        << total.response.unresolved << " times (a gap under 2r, or planes it could not all meet)\n";
  if (sc.settings.tissue_boundary) {
    const BoundaryStats& b = total.fluid.boundary;
    out << "  boundary         " << b.samples << " samples (at most " << b.binned << " binned and " << b.active
        << " active in a step); volumes per step: " << b.volumes_computed / steps << " summed, "
        << b.volumes_scaled / steps << " scaled by their triangle's area, " << b.volumes_kept / steps << " kept\n";
  }
  for (std::size_t c = 0; c < inside.part.size(); ++c)
    out << "  inside " << sc.tissue[inside.part[c]].name << ": " << inside.worst[c]
        << " particles at most over " << frames + 1 << " frames (ray parity, independent of the detector)\n";
  if (o.surface || o.images)
    out << "  blood surface    " << surface_ms / (frames + 1) << " ms per frame (last: " << blood_surface.triangles.size()
        << " triangles)" << (o.images ? ", picture " + std::to_string(image_ms / (frames + 1)) + " ms per frame" : "") << "\n";
  out << "  frames           " << frames + 1 << " in " << dir.string() << "/ (open blood.pvd"
      << (o.surface ? ", blood_surface.pvd" : "") << (has_tissue ? " and tissue.pvd" : "") << " in ParaView"
      << (o.images ? "; frame_NNNN.png" : "") << ")\n";
  // The same figures for tools: summary.json beside the frames.
  nlohmann::json js{{"scene", o.scene},
                    {"solver", std::string(solver_name(fs.solver))},
                    {"tissue_boundary", sc.settings.tissue_boundary},
                    {"detector", std::string(detector_name(sc.settings.detector))},
                    {"particles", sim.particles().size()},
                    {"emitted", total.emitted},
                    {"removed", total.fluid.removed_non_finite + total.fluid.removed_out_of_domain},
                    {"removed_non_finite", total.fluid.removed_non_finite},
                    {"contacts_per_step", total.contacts / steps},
                    {"response_moved", total.response.particles_moved},
                    {"response_returned_to_start", total.response.returned_to_start},
                    {"response_unresolved", total.response.unresolved},
                    {"triangles", sim.tissue().triangle_count()},
                    {"frames", frames + 1},
                    {"steps", total.steps},
                    {"simulated_s", sim.time()},
                    {"wall_s", sim_wall},
                    {"real_time_factor", sim_wall > 0 ? sim.time() / sim_wall : 0.0},
                    {"mean_dt_ms", 1e3 * sim.time() / steps},
                    {"max_speed", total.fluid.max_speed},
                    {"frames_with_blood_inside", frames_with_inside},
                    {"cuts", cuts}};
  nlohmann::json phases{{"grid", total.fluid.grid_ms / steps},         {"neighbours", total.fluid.neighbor_ms / steps},
                        {"boundary", total.fluid.boundary.ms / steps}, {"density", total.fluid.density_ms / steps},
                        {"forces", total.fluid.force_ms / steps},      {"pressure", total.fluid.pressure_ms / steps},
                        {"integrate", total.fluid.integrate_ms / steps}, {"collision", total.detect_ms / steps},
                        {"response", total.response_ms / steps},       {"total", total.total_ms() / steps}};
  js["ms_per_step"] = phases;
  js["steps_limited_by"] = step_limits_json(total.fluid.limited_by);
  if (sc.settings.tissue_boundary) {
    const BoundaryStats& b = total.fluid.boundary;
    js["boundary"] = {{"samples", b.samples},
                      {"binned_max", b.binned},
                      {"active_max", b.active},
                      {"volumes_summed_per_step", b.volumes_computed / steps},
                      {"volumes_scaled_per_step", b.volumes_scaled / steps},
                      {"volumes_kept_per_step", b.volumes_kept / steps}};
  }
  if (fs.solver == SolverKind::Pbf) {
    js["density_iterations_per_step"] = total.fluid.pressure_iterations / steps;
    js["worst_mean_compression"] = total.fluid.density_error;
  }
  if (fs.solver == SolverKind::Dfsph) {
    js["density_iterations_per_step"] = total.fluid.pressure_iterations / steps;
    js["divergence_iterations_per_step"] = total.fluid.divergence_iterations / steps;
    js["worst_mean_compression"] = total.fluid.density_error;
    js["gauss_seidel_rescues"] = total.fluid.gauss_seidel_rescues;
    js["divergence_runaways"] = total.fluid.divergence_runaways;
    js["projection_rescues"] = total.fluid.projection_rescues;
    js["pair_relistings"] = total.fluid.pair_relistings;
    js["particle_compression_max"] = total.fluid.max_compression;
  }
  nlohmann::json inside_js = nlohmann::json::array();
  for (std::size_t c = 0; c < inside.part.size(); ++c)
    inside_js.push_back({{"part", sc.tissue[inside.part[c]].name}, {"most_particles_inside", inside.worst[c]}});
  js["closed_parts"] = inside_js;
  {
    std::ofstream f(dir / "summary.json");
    f << js.dump(2) << "\n";
    if (!f) return fail(err, "cannot write '" + (dir / "summary.json").string() + "'", 1);
  }
  if (total.fluid.removed_non_finite > 0)
    return fail(err, std::to_string(total.fluid.removed_non_finite) + " particles became non-finite and were removed", 1);
  if (frames_with_inside > 0)
    return fail(err, "particles ended inside a closed tissue part in " + std::to_string(frames_with_inside) + " frames", 1);
  return 0;
}

}  // namespace hemo::apps
