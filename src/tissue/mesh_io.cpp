#include <tiny_obj_loader.h>

#include <algorithm>
#include <charconv>
#include <cctype>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <unordered_map>

#include "hemo/surface.hpp"

namespace hemo {
namespace {

constexpr std::uint64_t kMaxElements = 200'000'000;  // absurd sizes are rejected, not allocated

Status fail(const std::filesystem::path& p, const std::string& what) {
  return Status::error("mesh '" + p.string() + "': " + what);
}

/// A value read from a file, for a message: shortest form ("4e+09", "nan", "2.5").
std::string number_text(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

/// The number [first, last) spells, whole (a leading '+' allowed, as strtod allows it; from_chars
/// does not): false for a word, a number followed by more, or nothing.
bool parse_number(const char* first, const char* last, double& v) {
  if (last - first > 1 && *first == '+') ++first;
  const auto [stop, ec] = std::from_chars(first, last, v);
  return ec == std::errc() && stop == last;
}

/// Triangle soup -> indexed mesh, merging bit-identical positions.
void add_soup_triangle(SurfaceMesh& m, const Vec3f (&v)[3], bool weld,
                       std::unordered_map<std::string, std::uint32_t>& index) {
  Triangle t;
  for (int k = 0; k < 3; ++k) {
    if (weld) {
      std::string key(reinterpret_cast<const char*>(v[k].data()), 3 * sizeof(float));
      auto [it, inserted] = index.try_emplace(key, static_cast<std::uint32_t>(m.vertices.size()));
      if (inserted) m.vertices.push_back(v[k]);
      t[k] = it->second;
    } else {
      t[k] = static_cast<std::uint32_t>(m.vertices.size());
      m.vertices.push_back(v[k]);
    }
  }
  m.triangles.push_back(t);
}

Status read_stl(const std::filesystem::path& p, const std::string& data, SurfaceMesh& m, bool weld) {
  std::unordered_map<std::string, std::uint32_t> index;
  bool binary = false;
  std::uint32_t n = 0;
  if (data.size() >= 84) {
    std::memcpy(&n, data.data() + 80, 4);
    binary = data.size() == 84 + 50ull * n;
  }
  if (binary) {
    if (n == 0) return fail(p, "binary STL with no triangles");
    m.triangles.reserve(n);
    for (std::uint32_t t = 0; t < n; ++t) {
      const char* rec = data.data() + 84 + 50ull * t + 12;  // skip the stored normal
      Vec3f v[3];
      for (int k = 0; k < 3; ++k) std::memcpy(v[k].data(), rec + 12 * k, 12);
      add_soup_triangle(m, v, weld, index);
    }
    return {};
  }
  // ASCII: "solid ... facet normal ... outer loop vertex x y z (x3) endloop endfacet ... endsolid"
  if (lower(data.substr(0, std::min<std::size_t>(data.size(), 5))) != "solid")
    return fail(p, data.size() >= 84 ? "neither a binary STL (size " + std::to_string(data.size()) +
                                           " bytes does not match its triangle count " +
                                           std::to_string(n) + ") nor an ASCII STL"
                                     : "file too short for an STL (" + std::to_string(data.size()) + " bytes)");
  std::istringstream in(data);
  std::string word;
  Vec3f v[3];
  int corner = 0;
  std::size_t line_vertices = 0;
  while (in >> word) {
    word = lower(word);
    if (word == "vertex") {
      if (corner >= 3) return fail(p, "ASCII STL facet with more than 3 vertices");
      if (!(in >> v[corner].x() >> v[corner].y() >> v[corner].z()))
        return fail(p, "ASCII STL vertex " + std::to_string(line_vertices) + " has unreadable coordinates");
      ++corner;
      ++line_vertices;
    } else if (word == "endloop") {
      if (corner != 3) return fail(p, "ASCII STL facet with " + std::to_string(corner) + " vertices");
      add_soup_triangle(m, v, weld, index);
      corner = 0;
    }
  }
  if (m.triangles.empty()) return fail(p, "ASCII STL with no facets");
  return {};
}

/// The "v" lines of an OBJ text: tinyobjloader reads an unreadable or missing coordinate as 0
/// ("v abc 0 0", "v 1 0" became points of the mesh), so each line must hold three numbers
/// (then an optional w, or r g b) before the text goes to it.
Status check_obj_vertices(const std::filesystem::path& p, const std::string& data) {
  const char* c = data.data();
  const char* const end = c + data.size();
  auto blank = [](char ch) { return ch == ' ' || ch == '\t' || ch == '\r' || ch == '\v' || ch == '\f'; };
  for (std::size_t lineno = 1; c < end; ++lineno) {
    const char* eol = static_cast<const char*>(std::memchr(c, '\n', static_cast<std::size_t>(end - c)));
    if (!eol) eol = end;
    while (c < eol && blank(*c)) ++c;
    if (c + 1 < eol && c[0] == 'v' && blank(c[1])) {  // a vertex position (not "vn", "vt")
      int count = 0;
      for (++c;;) {
        while (c < eol && blank(*c)) ++c;
        if (c == eol) break;
        const char* w = c;
        while (c < eol && !blank(*c)) ++c;
        double x = 0.0;
        if (!parse_number(w, c, x) || !std::isfinite(x))
          return fail(p, "OBJ line " + std::to_string(lineno) + ": vertex coordinate '" + std::string(w, c) +
                             "' is not a finite number");
        ++count;
      }
      if (count != 3 && count != 4 && count != 6)
        return fail(p, "OBJ line " + std::to_string(lineno) + ": a vertex needs 3 coordinates (then w, or r g b), got " +
                           std::to_string(count) + " values");
    }
    c = eol + 1;
  }
  return {};
}

Status read_obj(const std::filesystem::path& p, const std::string& data, SurfaceMesh& m) {
  if (Status s = check_obj_vertices(p, data); !s) return s;
  tinyobj::ObjReaderConfig cfg;
  cfg.triangulate = true;
  cfg.vertex_color = false;
  cfg.mtl_search_path = "";  // materials are irrelevant; a missing .mtl only warns
  tinyobj::ObjReader reader;
  // From the file, not from `data`: ParseFromString copies the text into a string stream (a
  // 300,000-vertex OBJ loaded in 0.69 s instead of 0.40 s).
  if (!reader.ParseFromFile(p.string(), cfg))
    return fail(p, "OBJ parse error: " + (reader.Error().empty() ? std::string("unknown") : reader.Error()));
  const auto& attrib = reader.GetAttrib();
  const std::size_t nv = attrib.vertices.size() / 3;
  m.vertices.resize(nv);
  for (std::size_t i = 0; i < nv; ++i)
    m.vertices[i] = Vec3f(attrib.vertices[3 * i], attrib.vertices[3 * i + 1], attrib.vertices[3 * i + 2]);
  for (const auto& shape : reader.GetShapes()) {
    const auto& idx = shape.mesh.indices;
    std::size_t k = 0;
    for (unsigned char fv : shape.mesh.num_face_vertices) {
      if (fv != 3) return fail(p, "OBJ face with " + std::to_string(fv) + " vertices after triangulation");
      Triangle t;
      for (int c = 0; c < 3; ++c) {
        const int vi = idx[k + c].vertex_index;
        if (vi < 0 || static_cast<std::size_t>(vi) >= nv)
          return fail(p, "OBJ face refers to vertex " + std::to_string(vi + 1) + " of " + std::to_string(nv));
        t[c] = static_cast<std::uint32_t>(vi);
      }
      m.triangles.push_back(t);
      k += 3;
    }
  }
  if (m.triangles.empty()) return fail(p, "OBJ file with no faces");
  return {};
}

/// PLY: ascii or binary_little_endian; element vertex with x, y, z (any scalar type) and
/// element face with a list property of vertex indices. Other elements/properties are skipped.
Status read_ply(const std::filesystem::path& p, const std::string& data, SurfaceMesh& m) {
  std::istringstream hdr(data);
  std::string line;
  if (!std::getline(hdr, line) || line.rfind("ply", 0) != 0) return fail(p, "missing 'ply' magic line");
  struct Prop {
    std::string name, type, count_type;  // count_type non-empty for lists
  };
  struct Element {
    std::string name;
    std::uint64_t count = 0;
    std::vector<Prop> props;
  };
  std::vector<Element> elems;
  std::string format;
  while (std::getline(hdr, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::string kw;
    ls >> kw;
    if (kw == "format") ls >> format;
    else if (kw == "element") {
      Element e;
      ls >> e.name >> e.count;
      if (!ls || e.count > kMaxElements) return fail(p, "PLY element line '" + line + "' is malformed or absurdly large");
      elems.push_back(e);
    } else if (kw == "property") {
      if (elems.empty()) return fail(p, "PLY property before any element");
      Prop pr;
      ls >> pr.type;
      if (pr.type == "list") ls >> pr.count_type >> pr.type;
      ls >> pr.name;
      if (!ls) return fail(p, "PLY property line '" + line + "' is malformed");
      elems.back().props.push_back(pr);
    } else if (kw == "end_header") break;
  }
  if (format != "ascii" && format != "binary_little_endian")
    return fail(p, "PLY format '" + format + "' is not supported (ascii or binary_little_endian)");
  const std::size_t body = static_cast<std::size_t>(hdr.tellg());
  if (hdr.fail()) return fail(p, "PLY header has no end_header");
  auto size_of = [](const std::string& t) -> int {
    if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
    if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
    if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32") return 4;
    if (t == "double" || t == "float64") return 8;
    return 0;
  };
  for (const Element& e : elems)
    for (const Prop& pr : e.props)
      if (!size_of(pr.type) || (!pr.count_type.empty() && !size_of(pr.count_type)))
        return fail(p, "PLY property '" + pr.name + "' has unknown type");
  const bool ascii = format == "ascii";
  std::size_t pos = body;
  std::istringstream text(ascii ? data.substr(body) : std::string());
  bool truncated = false;
  std::string bad_word;  // ASCII: the first value that is not a number
  auto read_value = [&](const std::string& t) -> double {
    if (ascii) {
      std::string w;
      if (!(text >> w)) { truncated = true; return 0; }
      double v = 0.0;
      if (!parse_number(w.data(), w.data() + w.size(), v)) {
        if (bad_word.empty()) bad_word = w;
        truncated = true;
        return 0;
      }
      return v;
    }
    const int n = size_of(t);
    if (pos + n > data.size()) { truncated = true; return 0; }
    const char* c = data.data() + pos;
    pos += n;
    if (t == "char" || t == "int8") return static_cast<std::int8_t>(*c);
    if (t == "uchar" || t == "uint8") return static_cast<std::uint8_t>(*c);
    if (t == "short" || t == "int16") { std::int16_t v; std::memcpy(&v, c, 2); return v; }
    if (t == "ushort" || t == "uint16") { std::uint16_t v; std::memcpy(&v, c, 2); return v; }
    if (t == "int" || t == "int32") { std::int32_t v; std::memcpy(&v, c, 4); return v; }
    if (t == "uint" || t == "uint32") { std::uint32_t v; std::memcpy(&v, c, 4); return v; }
    if (t == "float" || t == "float32") { float v; std::memcpy(&v, c, 4); return v; }
    double v; std::memcpy(&v, c, 8); return v;
  };
  bool have_vertices = false;
  for (const Element& e : elems) {
    const bool is_vertex = e.name == "vertex", is_face = e.name == "face";
    if (is_vertex) { m.vertices.resize(e.count); have_vertices = true; }
    for (std::uint64_t i = 0; i < e.count; ++i) {
      for (const Prop& pr : e.props) {
        if (pr.count_type.empty()) {
          const double v = read_value(pr.type);
          if (is_vertex) {
            if (pr.name == "x") m.vertices[i].x() = static_cast<float>(v);
            else if (pr.name == "y") m.vertices[i].y() = static_cast<float>(v);
            else if (pr.name == "z") m.vertices[i].z() = static_cast<float>(v);
          }
        } else {
          const double cnt = read_value(pr.count_type);
          // Written so that a NaN fails too (its cast to a size would be undefined).
          if (!(cnt >= 0 && cnt <= 1000 && cnt == std::floor(cnt)))
            return fail(p, "PLY element '" + e.name + "' " + std::to_string(i) + ": list length " + number_text(cnt) +
                               " is not a whole number from 0 to 1000");
          std::vector<double> idx(static_cast<std::size_t>(cnt));
          for (double& v : idx) v = read_value(pr.type);
          if (is_face && (pr.name == "vertex_indices" || pr.name == "vertex_index")) {
            if (idx.size() < 3) return fail(p, "PLY face " + std::to_string(i) + " has fewer than 3 vertices");
            // An index must be a whole number that fits the triangles' 32 bits (a cast of anything
            // else is undefined, and a fraction would silently pick a vertex); the mesh's
            // validation then checks it against the vertex count.
            for (const double v : idx)
              if (!(v >= 0 && v < 4294967295.0 && v == std::floor(v)))
                return fail(p, "PLY face " + std::to_string(i) + ": vertex index " + number_text(v) +
                                   " is not a whole number from 0 to 4294967294");
            for (std::size_t k = 1; k + 1 < idx.size(); ++k) {  // fan-triangulate polygons
              m.triangles.push_back({static_cast<std::uint32_t>(idx[0]), static_cast<std::uint32_t>(idx[k]),
                                     static_cast<std::uint32_t>(idx[k + 1])});
            }
          }
        }
        if (!bad_word.empty())
          return fail(p, "PLY element '" + e.name + "' " + std::to_string(i) + ": '" + bad_word + "' is not a number");
        if (truncated) return fail(p, "PLY data ends early in element '" + e.name + "' " + std::to_string(i));
      }
    }
  }
  if (!have_vertices) return fail(p, "PLY has no vertex element");
  if (m.triangles.empty()) return fail(p, "PLY has no faces");
  return {};
}

}  // namespace

Status load_mesh(const std::filesystem::path& path, SurfaceMesh& out, const MeshLoadOptions& options) {
  out = SurfaceMesh{};
  if (!(options.scale > 0.0f) || !std::isfinite(options.scale))
    return fail(path, "scale must be a positive finite number");
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return fail(path, "no such file");
  const std::string ext = lower(path.extension().string());
  if (ext != ".obj" && ext != ".stl" && ext != ".ply")
    return fail(path, "unknown mesh format '" + ext + "' (use .obj, .stl or .ply)");
  std::ifstream f(path, std::ios::binary);
  if (!f) return fail(path, "cannot open");
  const std::string data((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (data.empty()) return fail(path, "file is empty");
  Status s;
  if (ext == ".obj") s = read_obj(path, data, out);
  else if (ext == ".stl") s = read_stl(path, data, out, options.weld);
  else s = read_ply(path, data, out);
  if (!s) { out = SurfaceMesh{}; return s; }
  for (Vec3f& v : out.vertices) v *= options.scale;
  if (Status v = validate_mesh(out); !v) {
    out = SurfaceMesh{};
    return fail(path, v.message());
  }
  return {};
}

Status save_stl(const std::filesystem::path& path, const SurfaceMesh& mesh) {
  std::ofstream f(path, std::ios::binary);
  if (!f) return Status::error("cannot open '" + path.string() + "' for writing");
  char header[80] = "hemo binary STL";
  f.write(header, 80);
  const std::uint32_t n = static_cast<std::uint32_t>(mesh.triangles.size());
  f.write(reinterpret_cast<const char*>(&n), 4);
  for (const Triangle& t : mesh.triangles) {
    const Vec3f& a = mesh.vertices[t[0]];
    const Vec3f& b = mesh.vertices[t[1]];
    const Vec3f& c = mesh.vertices[t[2]];
    Vec3f nrm = (b - a).cross(c - a);
    if (nrm.norm() > 0) nrm.normalize();
    f.write(reinterpret_cast<const char*>(nrm.data()), 12);
    for (const Vec3f* v : {&a, &b, &c}) f.write(reinterpret_cast<const char*>(v->data()), 12);
    const std::uint16_t attr = 0;
    f.write(reinterpret_cast<const char*>(&attr), 2);
  }
  if (!f) return Status::error("write failed for '" + path.string() + "'");
  return {};
}

}  // namespace hemo
