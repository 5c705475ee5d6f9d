#include "scene_file.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <unordered_map>

#include <nlohmann/json.hpp>

#include "validation.hpp"

namespace hemo::apps {
namespace {

using nlohmann::json;

struct SceneError {
  std::string message;
};

[[noreturn]] void fail(const std::string& message) { throw SceneError{message}; }

std::string type_of(const json& j) {
  if (j.is_null()) return "null";
  if (j.is_boolean()) return "a boolean";
  if (j.is_number()) return "a number";
  if (j.is_string()) return "a string";
  if (j.is_array()) return "an array";
  return "an object";
}

/// Reads one JSON object strictly: every key read is remembered, and finish() rejects the
/// others (a misspelt key would otherwise be silently ignored and its default used).
class Reader {
 public:
  Reader(const json& j, std::string path) : j_(j), path_(std::move(path)) {
    if (!j.is_object()) fail(where() + "expected an object, got " + type_of(j));
  }
  ~Reader() noexcept(false) {
    if (std::uncaught_exceptions() == 0) finish();
  }
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  std::string key_path(const char* key) const { return path_.empty() ? key : path_ + "." + key; }
  const json* find(const char* key) {
    known_.push_back(key);
    const auto it = j_.find(key);
    return it == j_.end() ? nullptr : &*it;
  }
  /// A number in [lo, hi] (both inclusive); absent: out unchanged.
  template <class T>
  void number(const char* key, T& out, double lo, double hi) {
    const json* v = find(key);
    if (!v) return;
    if (!v->is_number()) fail(key_path(key) + ": expected a number, got " + type_of(*v));
    const double x = v->get<double>();
    if (!std::isfinite(x) || x < lo || x > hi) {
      std::ostringstream m;
      m << key_path(key) << ": " << x << " is out of range (" << lo << " to " << hi << ")";
      fail(m.str());
    }
    if constexpr (std::is_integral_v<T>) {
      if (x != std::floor(x)) fail(key_path(key) + ": expected a whole number");
    }
    out = static_cast<T>(x);
  }
  void vec3(const char* key, Vec3f& out, double bound = 1e6) {
    const json* v = find(key);
    if (!v) return;
    if (!v->is_array() || v->size() != 3) fail(key_path(key) + ": expected [x, y, z], got " + type_of(*v));
    for (int a = 0; a < 3; ++a) {
      const json& c = (*v)[a];
      if (!c.is_number()) fail(key_path(key) + "[" + std::to_string(a) + "]: expected a number, got " + type_of(c));
      const double x = c.get<double>();
      if (!std::isfinite(x) || std::fabs(x) > bound) {
        std::ostringstream m;
        m << key_path(key) << "[" << a << "]: " << x << " is out of range (|x| <= " << bound << ")";
        fail(m.str());
      }
      out[a] = static_cast<float>(x);
    }
  }
  void string(const char* key, std::string& out) {
    const json* v = find(key);
    if (!v) return;
    if (!v->is_string()) fail(key_path(key) + ": expected a string, got " + type_of(*v));
    out = v->get<std::string>();
  }
  /// A named setting (an enum's name): parse(name, out) must know it, else the message lists
  /// `options`.
  template <class E>
  void choice(const char* key, E& out, bool (*parse)(std::string_view, E&), const char* options) {
    std::string name;
    string(key, name);
    if (!name.empty() && !parse(name, out)) fail(key_path(key) + ": '" + name + "' is not " + options);
  }
  void boolean(const char* key, bool& out) {
    const json* v = find(key);
    if (!v) return;
    if (!v->is_boolean()) fail(key_path(key) + ": expected true or false, got " + type_of(*v));
    out = v->get<bool>();
  }
  /// A required vector.
  Vec3f required_vec3(const char* key) {
    if (!j_.contains(key)) fail(key_path(key) + ": missing (required)");
    Vec3f v;
    vec3(key, v);
    return v;
  }
  /// Each element of an array of objects (absent: none).
  template <class F>
  void each(const char* key, F&& f) {
    const json* v = find(key);
    if (!v) return;
    if (!v->is_array()) fail(key_path(key) + ": expected an array, got " + type_of(*v));
    for (std::size_t k = 0; k < v->size(); ++k) {
      Reader r((*v)[k], key_path(key) + "[" + std::to_string(k) + "]");
      f(r, k);
    }
  }
  /// A nested object, if present.
  template <class F>
  bool object(const char* key, F&& f) {
    const json* v = find(key);
    if (!v) return false;
    Reader r(*v, key_path(key));
    f(r);
    return true;
  }
  std::string where() const { return path_.empty() ? "" : path_ + ": "; }

 private:
  void finish() {
    for (auto it = j_.begin(); it != j_.end(); ++it) {
      if (std::find(known_.begin(), known_.end(), it.key()) != known_.end()) continue;
      std::string list;
      for (const std::string& k : known_) list += (list.empty() ? "" : ", ") + k;
      fail("unknown key '" + key_path(it.key().c_str()) + "' (known here: " + list + ")");
    }
  }
  const json& j_;
  std::string path_;
  std::vector<std::string> known_;
};

void read_box(Reader& r, Vec3f& lo, Vec3f& hi) {
  lo = r.required_vec3("min");
  hi = r.required_vec3("max");
  if (!(lo.array() < hi.array()).all()) fail(r.where() + "min must be below max on every axis");
}

void read_fluid(Reader& r, FluidSettings& f) {
  r.choice("solver", f.solver, parse_solver, "wcsph, dfsph or pbf");
  r.number("particle_radius", f.particle_radius, 1e-6, 1.0);
  r.number("support_factor", f.support_factor, 2.0, 8.0);
  r.number("rest_density", f.rest_density, 1.0, 1e5);
  r.number("dynamic_viscosity", f.dynamic_viscosity, 0.0, 1e3);
  r.choice("viscosity_model", f.viscosity_model, parse_viscosity_model, "newtonian or carreau");
  r.object("carreau", [&](Reader& c) {
    c.number("mu0", f.carreau.mu0, 0.0, 1e3);
    c.number("mu_inf", f.carreau.mu_inf, 0.0, 1e3);
    c.number("lambda", f.carreau.lambda, 0.0, 1e4);
    c.number("n", f.carreau.n, 1e-3, 1.0);
  });
  r.number("artificial_viscosity", f.artificial_viscosity, 0.0, 1.0);
  r.number("xsph", f.xsph, 0.0, 1.0);
  r.number("speed_of_sound", f.speed_of_sound, 0.0, 1e4);
  r.number("tait_exponent", f.tait_exponent, 1.0, 7.0);
  r.vec3("gravity", f.gravity, 1e4);
  r.number("cfl", f.cfl, 1e-3, 4.0);
  r.number("max_time_step", f.max_time_step, 1e-7, 1.0);
  r.number("density_tolerance", f.density_tolerance, 1e-6, 0.1);
  r.number("divergence_tolerance", f.divergence_tolerance, 1e-6, 0.1);
  r.number("max_iterations", f.max_iterations, 2, 100000);
  r.number("relaxation", f.relaxation, 1e-3, 1.999);
  r.choice("density_solver", f.density_solver, parse_density_solver, "jacobi or gauss_seidel");
  r.number("numerical_viscosity", f.numerical_viscosity, -1.0, 10.0);
  r.number("boundary_viscosity", f.boundary_viscosity, -1.0, 1e3);
  r.number("surface_tension", f.surface_tension, 0.0, 1e3);
  r.number("adhesion", f.adhesion, 0.0, 1e3);
  r.choice("boundary_model", f.boundary_model, parse_boundary_model, "akinci or short");
  r.number("boundary_spacing", f.boundary_spacing, 0.0, 1.0);
  f.domain.enabled = r.object("domain", [&](Reader& d) {
    read_box(d, f.domain.box.lo, f.domain.box.hi);
    d.number("friction", f.domain.friction, 0.0, 100.0);
    d.number("restitution", f.domain.restitution, 0.0, 1.0);
  });
  r.object("kill_box", [&](Reader& k) { read_box(k, f.kill_box.lo, f.kill_box.hi); });
}

void read_motion(Reader& r, PartMotion& m) {
  std::string type = "still";
  r.string("type", type);
  if (type == "still") {
    m.kind = PartMotion::Kind::Still;
  } else if (type == "squash") {
    m.kind = PartMotion::Kind::Squash;
    m.amplitude = 0.1f;
    r.number("amplitude", m.amplitude, 0.0, 0.9);
    m.has_center = r.find("center") != nullptr;
    r.vec3("center", m.center);
  } else if (type == "oscillate") {
    m.kind = PartMotion::Kind::Oscillate;
    r.vec3("offset", m.offset, 100.0);
  } else {
    fail(r.key_path("type") + ": '" + type + "' is not still, squash or oscillate");
  }
  if (m.kind != PartMotion::Kind::Still) {
    m.frequency = 1.0f;
    r.number("frequency", m.frequency, 0.0, 1e3);
  }
}

void read_part(Reader& r, const std::filesystem::path& base_dir, TissuePart& part) {
  std::string mesh;
  r.string("mesh", mesh);
  const bool has_box = r.find("box") != nullptr;
  if (mesh.empty() == !has_box) fail(r.where() + "give either \"mesh\" (a file) or \"box\" (an open box), not both");
  if (!mesh.empty()) {
    MeshLoadOptions opt;
    r.number("scale", opt.scale, 1e-9, 1e9);
    r.boolean("weld", opt.weld);
    const std::filesystem::path path = std::filesystem::path(mesh).is_absolute() ? std::filesystem::path(mesh) : base_dir / mesh;
    if (Status s = load_mesh(path, part.rest, opt); !s) fail(r.key_path("mesh") + ": " + s.message());
    part.name = std::filesystem::path(mesh).filename().string();
  } else {
    Vec3f lo, hi;
    r.object("box", [&](Reader& b) { read_box(b, lo, hi); });
    float tile = 0.0f;
    r.number("tile", tile, 0.0, 1e3);
    // Checked before anything is allocated: a tiny tile or a huge box asks for billions.
    if (const double n = open_box_triangles(lo, hi, tile); n > kMaxBoxTriangles) {
      std::ostringstream m;
      m << r.key_path("tile") << ": a tile of " << tile << " m makes " << n << " triangles on this box; at most "
        << kMaxBoxTriangles << " (a larger tile or a smaller box)";
      fail(m.str());
    }
    part.rest = open_box(lo, hi, tile);
    part.name = "box";
  }
  Vec3f t(0, 0, 0);
  r.vec3("translate", t);
  for (Vec3f& v : part.rest.vertices) v += t;
  if (part.rest.triangles.empty()) fail(r.where() + "the part has no triangles");
  if (Status s = validate_mesh(part.rest); !s) fail(r.where() + s.message());
  r.object("motion", [&](Reader& m) { read_motion(m, part.motion); });
  r.object("cut", [&](Reader& c) {
    part.cut.given = true;
    c.number("time", part.cut.time, 0.0, 1e6);
    part.cut.point = c.required_vec3("point");
    part.cut.normal = c.required_vec3("normal");
    c.number("gap", part.cut.gap, 0.0, 1.0);
    c.number("opening", part.cut.opening, 1e-3, 1e3);
    if (!(part.cut.normal.norm() > 0.0f)) fail(c.key_path("normal") + ": must not be zero");
    part.cut.normal.normalize();
  });
  if (part.motion.kind == PartMotion::Kind::Squash && !part.motion.has_center) {
    Aabb box;
    for (const Vec3f& v : part.rest.vertices) box.extend(v);
    part.motion.center = Vec3f(0.5f * (box.lo.x() + box.hi.x()), 0.5f * (box.lo.y() + box.hi.y()), box.lo.z());
  }
  part.closed = is_closed(part.rest);
  if (part.cut.given) {
    part.cut_rest = cut_mesh(part.rest, part.cut.point, part.cut.normal, part.cut_side);
    if (std::count(part.cut_side.begin(), part.cut_side.end(), 1.0f) == 0 ||
        std::count(part.cut_side.begin(), part.cut_side.end(), -1.0f) == 0)
      fail(r.key_path("cut") + ": the plane misses the part (all its triangles lie on one side)");
    part.cut_closed = is_closed(part.cut_rest);
  }
}

std::size_t lattice_count(const FluidBlock& b, float d) {
  double n = 1.0;
  for (int a = 0; a < 3; ++a) n *= std::floor((b.hi[a] - b.lo[a]) / d + 1e-4);
  return n > 1e15 ? std::size_t{1'000'000'000'000'000} : static_cast<std::size_t>(n);
}

void read_scene(const json& j, const std::filesystem::path& base_dir, SceneFile& sc) {
  Reader r(j, "");
  r.string("description", sc.description);
  r.number("duration", sc.duration, 0.0, 3600.0);
  r.number("fps", sc.fps, 1.0, 1000.0);
  SimulationSettings& s = sc.settings;
  r.object("fluid", [&](Reader& f) { read_fluid(f, s.fluid); });
  r.each("blocks", [&](Reader& b, std::size_t) {
    FluidBlock blk;
    read_box(b, blk.lo, blk.hi);
    b.vec3("velocity", blk.velocity, 1e3);
    sc.blocks.push_back(blk);
  });
  r.each("emitters", [&](Reader& e, std::size_t) {
    Emitter em;
    em.center = e.required_vec3("center");
    e.vec3("velocity", em.velocity, 1e3);
    e.number("radius", em.radius, 0.0, 10.0);
    e.number("start", em.start, 0.0, 1e9);
    e.number("stop", em.stop, 0.0, 1e30);
    e.number("max_particles", em.max_particles, 0, 1e12);
    if (em.stop < em.start) fail(e.where() + "stop lies before start");
    s.emitters.push_back(em);
  });
  r.object("camera", [&](Reader& c) {
    const bool eye = c.find("eye") != nullptr, target = c.find("target") != nullptr, up = c.find("up") != nullptr;
    if (eye != target || (up && !eye))
      fail(c.where() + "give eye and target (and optionally up) together, or none (the default frames the domain)");
    sc.camera.given = eye;
    c.vec3("eye", sc.camera.eye);
    c.vec3("target", sc.camera.target);
    c.vec3("up", sc.camera.up);
    c.number("fov", sc.camera.fov_degrees, 1.0, 170.0);
    c.number("width", sc.camera.width, 16, 8192);
    c.number("height", sc.camera.height, 16, 8192);
    if (eye) {
      const Vec3f view = sc.camera.target - sc.camera.eye;
      if (!(view.norm() > 0.0f)) fail(c.where() + "eye and target must differ");
      if (!(sc.camera.up.norm() > 0.0f) || view.normalized().cross(sc.camera.up.normalized()).norm() < 1e-3f)
        fail(c.key_path("up") + ": must not be zero or along the view direction");
    }
  });
  r.object("tissue", [&](Reader& t) {
    t.boolean("boundary", s.tissue_boundary);
    t.number("friction", s.friction, 0.0, 100.0);
    t.number("restitution", s.restitution, 0.0, 1.0);
    t.boolean("two_way_coupling", s.two_way_coupling);
    t.number("max_motion", s.max_tissue_motion, 1e-3, 100.0);
    std::string det;
    t.string("detector", det);
    if (!det.empty()) {
      const auto kind = parse_detector(det);
      if (!kind) fail(t.key_path("detector") + ": '" + det + "' is not reused, paper, standalone or brute");
      s.detector = *kind;
    }
    t.each("parts", [&](Reader& p, std::size_t) {
      TissuePart part;
      read_part(p, base_dir, part);
      sc.tissue.push_back(std::move(part));
    });
  });
  if (Status st = s.validate(); !st) fail(st.message());
  // Sizes before anything is allocated: a typo of a unit (a block in millimetres in a scene in
  // metres) must not ask for billions of particles.
  const float d = s.fluid.spacing();
  std::size_t total = 0;
  for (std::size_t k = 0; k < sc.blocks.size(); ++k) {
    const FluidBlock& b = sc.blocks[k];
    const std::size_t n = lattice_count(b, d);
    if (n == 0) fail("blocks[" + std::to_string(k) + "]: thinner than one particle spacing on some axis");
    total += n;
    if (total > kMaxSceneParticles)
      fail("blocks[" + std::to_string(k) + "]: the blocks hold over " + std::to_string(kMaxSceneParticles) +
           " particles at this particle_radius (check the units: the scene is in metres)");
    if (s.fluid.domain.enabled && !(s.fluid.domain.box.contains(b.lo) && s.fluid.domain.box.contains(b.hi)))
      fail("blocks[" + std::to_string(k) + "]: lies partly outside fluid.domain");
    // Overlapping blocks would put particles on (or nearly on) each other, where the kernel's
    // gradient vanishes and no pressure can part them.
    for (std::size_t q = 0; q < k; ++q)
      if ((b.lo.array() < sc.blocks[q].hi.array()).all() && (sc.blocks[q].lo.array() < b.hi.array()).all())
        fail("blocks[" + std::to_string(k) + "]: overlaps blocks[" + std::to_string(q) + "]");
  }
  for (std::size_t k = 0; k < s.emitters.size(); ++k)
    if (s.emitters[k].max_particles > kMaxSceneParticles)
      fail("emitters[" + std::to_string(k) + "].max_particles: above the limit of " + std::to_string(kMaxSceneParticles));
  if (sc.blocks.empty() && s.emitters.empty()) fail("the scene has no blood: give \"blocks\" or \"emitters\"");
}

/// Closes the loop `rim` (vertices of `out` in the order of their side's boundary edges, each
/// cap triangle against its edge's direction). A fan from the loop's centre would make slivers
/// as long as the cut is wide (the liver's cut: 5-6 cm spokes a few millimetres wide at the rim),
/// which a boundary samples densely and a renderer shades badly. So the cap is rings: copies of
/// the rim scaled towards the centre, about two rim edges apart and with proportionally fewer
/// vertices, stitched ring to ring, the innermost fanned to the centre (rings one rim edge apart
/// made 3.5x the cap triangles, which cost the detector more than the boundary saved). The rings are made from
/// the loop in a canonical order (from its lowest original vertex), so that the two pieces' caps,
/// whose loops run in opposite directions, are the same surface and the pieces keep the organ's
/// volume.
[[gnu::noinline]] void cap_loop(const std::vector<std::uint32_t>& rim, const std::vector<std::uint32_t>& old_of,
                                float side_flag, SurfaceMesh& out, std::vector<float>& side) {
  const std::size_t m = rim.size();
  if (m < 3) return;  // (boundary edges a -> b and b -> a cannot both be: never)
  auto add_vertex = [&](const Vec3f& x) {
    out.vertices.push_back(x);
    side.push_back(side_flag);
    return static_cast<std::uint32_t>(out.vertices.size() - 1);
  };
  // The canonical order: from the lowest original vertex (once in the loop: the caller splits
  // loops through a vertex twice), towards its lower neighbour.
  std::size_t low = 0;
  for (std::size_t i = 0; i < m; ++i)
    if (old_of[rim[i]] < old_of[rim[low]]) low = i;
  const bool forward = old_of[rim[(low + 1) % m]] < old_of[rim[(low + m - 1) % m]];
  std::vector<std::uint32_t> ring0(m);  // the rim in canonical order
  for (std::size_t i = 0; i < m; ++i) ring0[i] = forward ? rim[(low + i) % m] : rim[(low + m - i) % m];
  std::vector<Vec3f> x(m);
  Vec3f centre = Vec3f::Zero();
  for (std::size_t i = 0; i < m; ++i) x[i] = out.vertices[ring0[i]], centre += x[i];
  centre /= static_cast<float>(m);
  // Triangles are made for the canonical order; the other direction flips them.
  auto triangle = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    out.triangles.push_back(forward ? Triangle{a, b, c} : Triangle{b, a, c});
  };
  std::vector<float> arc(m + 1, 0.0f);  // arc length to rim vertex i (arc[m]: the perimeter)
  double radius = 0.0;
  for (std::size_t i = 0; i < m; ++i) {
    arc[i + 1] = arc[i] + (x[(i + 1) % m] - x[i]).norm();
    radius += (x[i] - centre).norm();
  }
  const float perimeter = arc[m];
  radius /= static_cast<double>(m);
  // Rings about two rim edges apart; one (the plain fan) where the loop is small.
  const double edge = 2.0 * perimeter / static_cast<double>(m);  // the cap's edges: two of the rim's
  const int rings = (m < 4 || !(perimeter > 0.0f))
                        ? 1
                        : std::clamp(static_cast<int>(std::lround(radius / edge)), 1, 64);
  // Ring r's vertices and their places along it (fractions of the perimeter, from the start).
  std::vector<std::uint32_t> outer = ring0, inner;
  std::vector<float> outer_at(m), inner_at;
  for (std::size_t i = 0; i < m; ++i) outer_at[i] = arc[i] / perimeter;
  for (int r = 1; r < rings; ++r) {
    const float f = 1.0f - static_cast<float>(r) / static_cast<float>(rings);
    const std::size_t n = std::max<std::size_t>(3, static_cast<std::size_t>(std::lround(perimeter * f / edge)));
    inner.clear();
    inner_at.clear();
    std::size_t seg = 0;
    for (std::size_t j = 0; j < n; ++j) {
      const float t = perimeter * static_cast<float>(j) / static_cast<float>(n);
      while (seg + 1 < m && arc[seg + 1] <= t) ++seg;
      const float len = arc[seg + 1] - arc[seg];
      const float u = len > 0.0f ? std::clamp((t - arc[seg]) / len, 0.0f, 1.0f) : 0.0f;
      const Vec3f on_rim = x[seg] + u * (x[(seg + 1) % m] - x[seg]);
      inner.push_back(add_vertex(centre + f * (on_rim - centre)));
      inner_at.push_back(static_cast<float>(j) / static_cast<float>(n));
    }
    // The strip between the two rings: each step advances along whichever ring's next vertex
    // comes first (both end where they started).
    const std::size_t no = outer.size(), ni = inner.size();
    std::size_t i = 0, j = 0;
    while (i < no || j < ni) {
      const float next_o = i + 1 < no ? outer_at[i + 1] : 1.0f, next_i = j + 1 < ni ? inner_at[j + 1] : 1.0f;
      if (i < no && (j == ni || next_o <= next_i)) {
        triangle(outer[(i + 1) % no], outer[i], inner[j % ni]);
        ++i;
      } else {
        triangle(outer[i % no], inner[j], inner[(j + 1) % ni]);
        ++j;
      }
    }
    outer.swap(inner);
    outer_at.swap(inner_at);
  }
  const std::uint32_t c = add_vertex(centre);
  for (std::size_t i = 0; i < outer.size(); ++i) triangle(outer[(i + 1) % outer.size()], outer[i], c);
}

}  // namespace

void TissuePart::positions(double t, std::vector<Vec3f>& out, double topology_t) const {
  if (topology_t < 0.0) topology_t = t;
  const SurfaceMesh& m = mesh_at(topology_t);
  out.assign(m.vertices.begin(), m.vertices.end());
  if (is_cut(topology_t) && cut.gap > 0.0f) {
    // The pieces drawn apart, linearly over the opening time.
    const float open = static_cast<float>(std::min(1.0, (t - cut.time) / cut.opening));
    for (std::size_t v = 0; v < out.size(); ++v) out[v] += (0.5f * cut.gap * open * cut_side[v]) * cut.normal;
  }
  const double phase = 2.0 * 3.14159265358979323846 * motion.frequency * t;
  switch (motion.kind) {
    case PartMotion::Kind::Still:
      break;
    case PartMotion::Kind::Squash: {
      const double sn = std::sin(phase);
      const float k = static_cast<float>(motion.amplitude * sn * sn);
      for (Vec3f& p : out) {
        const Vec3f d = p - motion.center;
        p = motion.center + Vec3f(d.x() * (1 + 0.5f * k), d.y() * (1 + 0.5f * k), d.z() * (1 - k));
      }
      break;
    }
    case PartMotion::Kind::Oscillate: {
      const Vec3f shift = motion.offset * static_cast<float>(std::sin(phase));
      for (Vec3f& p : out) p += shift;
      break;
    }
  }
}

SurfaceMesh cut_mesh(const SurfaceMesh& mesh, const Vec3f& point, const Vec3f& normal, std::vector<float>& side) {
  SurfaceMesh out;
  side.clear();
  const std::size_t nv = mesh.vertices.size();
  std::vector<std::uint32_t> old_of;  // new vertex -> mesh vertex
  // New vertex of (old vertex, side), created when a triangle of that side first uses it.
  std::vector<std::int64_t> index[2] = {std::vector<std::int64_t>(nv, -1), std::vector<std::int64_t>(nv, -1)};
  auto vertex = [&](std::uint32_t v, int s) {
    std::int64_t& k = index[s][v];
    if (k < 0) {
      k = static_cast<std::int64_t>(out.vertices.size());
      out.vertices.push_back(mesh.vertices[v]);
      side.push_back(s == 0 ? 1.0f : -1.0f);
      old_of.push_back(v);
    }
    return static_cast<std::uint32_t>(k);
  };
  // Directed edges of side 0, to find its boundary: an edge whose reverse the side lacks. Only
  // the cut's own edges (whose reverse the mesh had, on the other side) are capped: the rim of an
  // open part stays open.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> edges, original;
  for (const Triangle& t : mesh.triangles)
    for (int e = 0; e < 3; ++e) original.push_back({t[e], t[(e + 1) % 3]});
  std::sort(original.begin(), original.end());
  for (const Triangle& t : mesh.triangles) {
    const Vec3f c = (mesh.vertices[t[0]] + mesh.vertices[t[1]] + mesh.vertices[t[2]]) / 3.0f;
    const int s = (c - point).dot(normal) >= 0.0f ? 0 : 1;
    const Triangle nt{vertex(t[0], s), vertex(t[1], s), vertex(t[2], s)};
    out.triangles.push_back(nt);
    if (s == 0)
      for (int e = 0; e < 3; ++e) edges.push_back({nt[e], nt[(e + 1) % 3]});
  }
  // The opening's loops are found on side 0 and capped on both sides: side 1's boundary edges
  // are side 0's reversed (an edge is cut where its two triangles went to different sides), and
  // loops found once are the same loops for both, so their caps are one surface and the pieces
  // keep the organ's volume. (Each side walking its own edges could pair them differently where
  // loops touch, into other simple loops, with other caps.)
  std::vector<std::pair<std::uint32_t, std::uint32_t>> sorted = edges;
  std::sort(sorted.begin(), sorted.end());
  // Boundary edges a -> b (no b -> a on this side), walked into loops; a vertex where loops
  // touch has several outgoing edges, each taken once.
  std::unordered_map<std::uint32_t, std::vector<std::uint32_t>> outgoing;
  for (const auto& [a, b] : edges)
    if (!std::binary_search(sorted.begin(), sorted.end(), std::make_pair(b, a)) &&
        std::binary_search(original.begin(), original.end(), std::make_pair(old_of[b], old_of[a])))
      outgoing[a].push_back(b);
  std::vector<std::uint32_t> starts;
  for (const auto& e : edges)
    if (outgoing.count(e.first)) starts.push_back(e.first);  // in triangle order: deterministic
  std::vector<std::vector<std::uint32_t>> simple_loops;  // side 0's vertices, in its edges' direction
  for (std::uint32_t start : starts) {
    std::vector<std::pair<std::uint32_t, std::uint32_t>> loop;
    std::uint32_t v = start;
    bool closed_loop = false;
    while (true) {
      auto it = outgoing.find(v);
      if (it == outgoing.end() || it->second.empty()) break;
      const std::uint32_t w = it->second.back();
      it->second.pop_back();
      loop.push_back({v, w});
      v = w;
      if (v == start) {
        closed_loop = true;
        break;
      }
    }
    // A chain that does not close (a cut through an open part, from rim to rim) is left open.
    if (loop.empty() || !closed_loop) continue;
    // A loop through a vertex twice (the two pieces' surfaces touch there) is split into simple
    // loops, each capped on its own: one cap over the whole figure-eight would join four
    // triangles at the edge from that vertex to its centre.
    std::vector<std::uint32_t> stack;
    std::unordered_map<std::uint32_t, std::size_t> at;  // vertex -> its place on the stack
    for (const auto& e : loop) {
      if (auto it = at.find(e.first); it != at.end()) {
        simple_loops.emplace_back(stack.begin() + static_cast<std::ptrdiff_t>(it->second), stack.end());
        for (std::size_t q = it->second + 1; q < stack.size(); ++q) at.erase(stack[q]);
        stack.resize(it->second + 1);
        continue;
      }
      at[e.first] = stack.size();
      stack.push_back(e.first);
    }
    simple_loops.push_back(std::move(stack));
  }
  // One call site for every cap, so that both sides' rings come from the same compiled
  // arithmetic (inlined twice, the stitching's comparisons of float places could differ in
  // their roundings, and the two caps would no longer be one surface).
  std::vector<std::uint32_t> rim;
  for (int s = 0; s < 2; ++s)
    for (const auto& loop : simple_loops) {
      rim.clear();
      for (std::size_t i = 0; i < loop.size(); ++i) {
        const std::uint32_t v = s == 0 ? loop[i] : loop[loop.size() - 1 - i];
        rim.push_back(static_cast<std::uint32_t>(index[s][old_of[v]]));
      }
      cap_loop(rim, old_of, s == 0 ? 1.0f : -1.0f, out, side);
    }
  return out;
}

SurfaceMesh SceneFile::combined_rest(double t) const {
  SurfaceMesh m;
  for (const TissuePart& p : tissue) {
    const SurfaceMesh& part = p.mesh_at(t);
    const auto v0 = static_cast<std::uint32_t>(m.vertices.size());
    m.vertices.insert(m.vertices.end(), part.vertices.begin(), part.vertices.end());
    for (const Triangle& tri : part.triangles) m.triangles.push_back({tri[0] + v0, tri[1] + v0, tri[2] + v0});
  }
  return m;
}

bool SceneFile::cut_between(double t0, double t1) const {
  return std::any_of(tissue.begin(), tissue.end(), [&](const TissuePart& p) { return p.is_cut(t1) && !p.is_cut(t0); });
}

void SceneFile::tissue_positions(double t, std::vector<Vec3f>& out, double topology_t) const {
  out.clear();
  std::vector<Vec3f> part;
  for (const TissuePart& p : tissue) {
    p.positions(t, part, topology_t);
    out.insert(out.end(), part.begin(), part.end());
  }
}

bool SceneFile::tissue_moves() const {
  return std::any_of(tissue.begin(), tissue.end(), [](const TissuePart& p) {
    return (p.motion.kind != PartMotion::Kind::Still && p.motion.frequency > 0.0f) || (p.cut.given && p.cut.gap > 0.0f);
  });
}

bool is_closed(const SurfaceMesh& mesh) {
  if (mesh.triangles.empty()) return false;
  std::unordered_map<std::uint64_t, int> edges;
  edges.reserve(3 * mesh.triangles.size());
  for (const Triangle& t : mesh.triangles)
    for (int e = 0; e < 3; ++e) {
      const std::uint32_t a = t[e], b = t[(e + 1) % 3];
      if (a == b) return false;
      ++edges[(std::uint64_t{std::min(a, b)} << 32) | std::max(a, b)];
    }
  return std::all_of(edges.begin(), edges.end(), [](const auto& e) { return e.second == 2; });
}

Status parse_scene(const std::string& text, const std::filesystem::path& base_dir, SceneFile& out) {
  out = SceneFile{};
  json j;
  try {
    j = json::parse(text, nullptr, true, /*ignore_comments=*/true);
  } catch (const json::parse_error& e) {
    return Status::error(std::string("not valid JSON: ") + e.what());
  } catch (const json::exception& e) {  // e.g. a number beyond a double's range (1e400)
    return Status::error(std::string("unreadable JSON: ") + e.what());
  }
  try {
    read_scene(j, base_dir, out);
  } catch (const SceneError& e) {
    out = SceneFile{};
    return Status::error(e.message);
  } catch (const json::exception& e) {  // a value the reader's own checks let through
    out = SceneFile{};
    return Status::error(std::string("unreadable value: ") + e.what());
  }
  return {};
}

namespace {

Status read_text(const std::filesystem::path& file, std::string& text) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return Status::error("scene '" + file.string() + "': cannot open the file");
  std::ostringstream s;
  s << in.rdbuf();
  text = s.str();
  return {};
}

}  // namespace

Status load_scene(const std::filesystem::path& file, SceneFile& out) {
  std::string text;
  if (Status s = read_text(file, text); !s) return s;
  if (Status s = parse_scene(text, file.parent_path(), out); !s)
    return Status::error("scene '" + file.string() + "': " + s.message());
  return {};
}

Status write_resolved_scene(const std::filesystem::path& scene, const std::filesystem::path& copy) {
  std::string text;
  if (Status s = read_text(scene, text); !s) return s;
  json j = json::parse(text, nullptr, false, /*ignore_comments=*/true);
  if (j.is_discarded()) return Status::error("scene '" + scene.string() + "': not valid JSON");
  if (j.contains("tissue") && j["tissue"].is_object() && j["tissue"].contains("parts") && j["tissue"]["parts"].is_array())
    for (json& part : j["tissue"]["parts"])
      if (part.is_object() && part.contains("mesh") && part["mesh"].is_string()) {
        const std::filesystem::path mesh(part["mesh"].get<std::string>());
        if (!mesh.is_absolute()) part["mesh"] = std::filesystem::absolute(scene.parent_path() / mesh).lexically_normal().string();
      }
  std::ofstream out(copy, std::ios::binary | std::ios::trunc);
  out << j.dump(2) << "\n";
  if (!out) return Status::error("cannot write '" + copy.string() + "'");
  return {};
}

}  // namespace hemo::apps
