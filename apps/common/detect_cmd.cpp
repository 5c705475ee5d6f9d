// `hemo detect`: contacts between particles (CSV) and a triangle mesh, as CSV.
// Contract (other tools read it): header `particle,triangle,distance`, one row per contact,
// 0-based indices, sorted by particle then triangle; summary on stderr; non-zero exit on error.
#include <omp.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <sstream>
#include <string_view>

#include "commands.hpp"
#include "contact_query.hpp"

namespace hemo::apps {
namespace {

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n\"");
  const auto e = s.find_last_not_of(" \t\r\n\"");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string tok;
  while (std::getline(ss, tok, ',')) out.push_back(trim(tok));
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out;
}

}  // namespace

/// Reads P.csv: header, then x,y,z or x,y,z,x_prev,y_prev,z_prev per line.
Status read_particles_csv(const std::string& path, ParticleArrays& p) {
  std::ifstream f(path);
  if (!f) return Status::error("particles '" + path + "': cannot open");
  std::string line;
  if (!std::getline(f, line)) return Status::error("particles '" + path + "': file is empty (a header line is required)");
  const std::vector<std::string> head = split(line);
  const bool with_prev = head.size() == 6;
  const std::vector<std::string> want3{"x", "y", "z"}, want6{"x", "y", "z", "x_prev", "y_prev", "z_prev"};
  if (!(head == want3 || head == want6))
    return Status::error("particles '" + path + "': header must be 'x,y,z' or 'x,y,z,x_prev,y_prev,z_prev', got '" +
                         trim(line) + "'");
  std::size_t lineno = 1;
  while (std::getline(f, line)) {
    ++lineno;
    if (trim(line).empty()) continue;
    const std::vector<std::string> cols = split(line);
    if (cols.size() != head.size())
      return Status::error("particles '" + path + "' line " + std::to_string(lineno) + ": expected " +
                           std::to_string(head.size()) + " values, got " + std::to_string(cols.size()));
    double v[6];
    for (std::size_t k = 0; k < cols.size(); ++k) {
      char* end = nullptr;
      v[k] = std::strtod(cols[k].c_str(), &end);
      if (cols[k].empty() || *end != '\0')
        return Status::error("particles '" + path + "' line " + std::to_string(lineno) + ": '" + cols[k] +
                             "' is not a number (column " + head[k] + ")");
      if (!std::isfinite(v[k]) || std::abs(v[k]) > 1e30)
        return Status::error("particles '" + path + "' line " + std::to_string(lineno) + ": column " + head[k] +
                             " is NaN, infinite or absurdly large (" + cols[k] + ")");
    }
    if (!with_prev) v[3] = v[0], v[4] = v[1], v[5] = v[2];
    p.x.push_back(static_cast<float>(v[0]));
    p.y.push_back(static_cast<float>(v[1]));
    p.z.push_back(static_cast<float>(v[2]));
    p.px.push_back(static_cast<float>(v[3]));
    p.py.push_back(static_cast<float>(v[4]));
    p.pz.push_back(static_cast<float>(v[5]));
  }
  return {};
}

namespace {

/// Why --out must not be replaced (empty: it may). A rerun writes over its own earlier output, so
/// tools that call `hemo detect` again with the same path keep working; any other existing file
/// (a mesh, a scene, someone's notes given by a slip of the path) is left alone.
std::string replaceable_output(const std::string& path) {
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(st)) return {};  // a new file (or an unreadable path: open says)
  if (std::filesystem::is_directory(st)) return "--out '" + path + "' is a folder; give a file path";
  if (!std::filesystem::is_regular_file(st)) return {};  // a device or pipe (/dev/stdout): nothing kept in it
  std::ifstream in(path, std::ios::binary);
  if (!in) return "--out '" + path + "' exists and cannot be read; refusing to overwrite it";
  // Its first bytes only (a large binary file may hold no line break at all).
  static constexpr std::string_view kHeader = "particle,triangle,distance";
  char head[kHeader.size() + 2] = {};
  in.read(head, sizeof head);
  const std::string_view got(head, static_cast<std::size_t>(in.gcount()));
  if (got.empty()) return {};  // empty
  if (got.substr(0, kHeader.size()) == kHeader &&
      (got.size() == kHeader.size() || got[kHeader.size()] == '\n' || got.substr(kHeader.size()) == "\r\n"))
    return {};
  return "--out '" + path +
         "' exists and is not a contacts file of hemo detect (its first line is not 'particle,triangle,distance'); "
         "refusing to overwrite it: remove it or give another path";
}

}  // namespace

int detect_command(const DetectOptions& o, std::ostream& out, std::ostream& err) {
  auto fail = [&](const std::string& msg) {
    err << "hemo detect: " << msg << "\n";
    return 2;
  };
  const auto kind = parse_detector(o.detector);
  if (!kind) return fail("unknown detector '" + o.detector + "' (reused, paper, standalone or brute)");
  // Lengths in the mesh's units; beyond 1e6 of them (a kilometre of millimetres) it is a typo.
  auto length_problem = [](const char* name, double v) {
    std::ostringstream msg;
    msg << name << " must be a positive length of at most 1e6 (got " << v << ")";
    return msg.str();
  };
  if (!(o.radius > 0.0) || !std::isfinite(o.radius) || o.radius > 1e6)
    return fail(length_problem("--radius", o.radius));
  const double support = o.support > 0.0 ? o.support : 4.0 * o.radius;
  if (!std::isfinite(support) || support > 1e6) return fail(length_problem("--support", support));
  if (!o.out.empty()) {
    std::error_code ec;
    for (const std::string& in : {o.mesh, o.mesh_prev, o.particles})
      if (!in.empty() && std::filesystem::exists(o.out, ec) && std::filesystem::equivalent(o.out, in, ec))
        return fail("--out '" + o.out + "' is one of the input files; refusing to overwrite it");
    if (const std::string why = replaceable_output(o.out); !why.empty()) return fail(why);
  }
  const double t0 = omp_get_wtime();
  // Unwelded: triangle corners then correspond one to one between MESH and MESH0 for any format.
  MeshLoadOptions mo;
  mo.weld = false;
  SurfaceMesh mesh;
  if (Status s = load_mesh(o.mesh, mesh, mo); !s) return fail(s.message());
  TissueSurface surface;
  if (!o.mesh_prev.empty()) {
    SurfaceMesh prev;
    if (Status s = load_mesh(o.mesh_prev, prev, mo); !s) return fail(s.message());
    if (prev.triangles != mesh.triangles || prev.vertices.size() != mesh.vertices.size())
      return fail("--mesh-prev '" + o.mesh_prev + "' must have the same triangles as '" + o.mesh + "' (" +
                  std::to_string(prev.triangles.size()) + " vs " + std::to_string(mesh.triangles.size()) +
                  " triangles, " + std::to_string(prev.vertices.size()) + " vs " +
                  std::to_string(mesh.vertices.size()) + " vertices)");
    if (Status s = surface.set_mesh(mesh, prev.vertices); !s) return fail(s.message());
  } else if (Status s = surface.set_mesh(mesh); !s) {
    return fail(s.message());
  }
  ParticleArrays p;
  if (Status s = read_particles_csv(o.particles, p); !s) return fail(s.message());
  const double t1 = omp_get_wtime();

  ContactQuery q;
  if (Status s = q.build_grid(p, surface, static_cast<float>(support), *kind, o.threads); !s) return fail(s.message());
  DetectSettings ds;
  ds.radius = static_cast<float>(o.radius);
  ds.threads = o.threads;
  std::vector<Contact> contacts;
  DetectStats st;
  if (Status s = q.detect(*kind, surface, ds, contacts, st); !s) return fail(s.message());
  const double t2 = omp_get_wtime();

  std::ofstream file;
  std::ostream* dst = &out;
  if (!o.out.empty()) {
    file.open(o.out, std::ios::trunc);
    if (!file) return fail("cannot open '" + o.out + "' for writing");
    dst = &file;
  }
  *dst << "particle,triangle,distance\n";
  char line[96];
  for (const Contact& c : contacts) {
    std::snprintf(line, sizeof line, "%u,%u,%.9g\n", c.particle, c.triangle, static_cast<double>(c.distance));
    *dst << line;
  }
  dst->flush();
  if (!*dst) return fail("write failed for '" + (o.out.empty() ? std::string("stdout") : o.out) + "'");

  err << "hemo detect: detector " << o.detector << ", " << p.size() << " particles, " << surface.triangle_count()
      << " triangles (" << surface.degenerate_count() << " degenerate skipped), radius " << o.radius
      << ", grid cell " << q.grid().cell_size() << (q.grid().dense() ? " (dense " : " (sparse ")
      << q.grid().dims().x() << "x" << q.grid().dims().y() << "x" << q.grid().dims().z() << ")\n"
      << "  contacts " << contacts.size() << ", exact tests " << st.candidates << ", capped " << st.capped << "\n"
      << "  time: load " << 1e3 * (t1 - t0) << " ms, grid " << q.grid_ms() << " ms, prepare " << st.prepare_ms
      << " ms, search " << st.search_ms << " ms, sort " << st.sort_ms << " ms (total detection "
      << 1e3 * (t2 - t1) << " ms)\n";
  return 0;
}

}  // namespace hemo::apps
