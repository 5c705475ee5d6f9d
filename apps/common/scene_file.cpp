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
  r.boolean("projection_rescue", f.projection_rescue);
  r.boolean("pairs_at_prediction", f.pairs_at_prediction);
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
