// `hemo bench collision`: the paper's Tables 1 and 2 (Shi, Chen & Liao 2020), side by side.
#include <omp.h>

#include <nlohmann/json.hpp>
#include <ostream>

#include "commands.hpp"
#include "contact_query.hpp"
#include "workloads.hpp"

namespace hemo::apps {
namespace {

/// The paper's figures given in our brief (ms): corners of Tables 1/2 only.
struct PaperFigure {
  std::size_t particles, triangles;
  double reused_ms, conventional_ms;
};
constexpr PaperFigure kPaper[] = {{2200, 2052, 1.1, 5.2}, {8100, 13070, 7.8, 33.1}};

const PaperFigure* paper_figure(std::size_t p, std::size_t t) {
  for (const PaperFigure& f : kPaper)
    if (f.particles == p && f.triangles == t) return &f;
  return nullptr;
}

struct Row {
  std::size_t particles, triangles;
  std::string mesh;
  DetectorKind kind;
  double median_ms, grid_ms;
  std::size_t contacts, candidates, calls;
  std::size_t missed;  // vs the reused set (paper only)
  double prepare_ms = 0, search_ms = 0, sort_ms = 0;  // phases of the last call
};

}  // namespace

int bench_collision(const CollisionBenchOptions& o, std::ostream& out, std::ostream& err) {
  const float r = 0.001f, h = 0.004f;
  struct MeshCase {
    std::string name;
    SurfaceMesh mesh;
  };
  std::vector<MeshCase> meshes;
  for (const char* f : {"liver_openhelp_2052.stl", "liver_openhelp_4410.stl", "liver_openhelp_13070.stl"}) {
    MeshCase m{f, {}};
    if (Status s = load_data_mesh(f, m.mesh); !s) {
      err << "hemo bench collision: " << s.message() << "\n";
      return 1;
    }
    meshes.push_back(std::move(m));
  }
  struct Case {
    std::size_t mesh;
    std::size_t particles;
    std::vector<DetectorKind> kinds;
  };
  std::vector<Case> cases;
  const std::vector<DetectorKind> all{DetectorKind::Reused, DetectorKind::Standalone, DetectorKind::Paper, DetectorKind::Brute};
  for (std::size_t m = 0; m < 3; ++m)
    for (std::size_t n : {2200, 4800, 8100}) cases.push_back({m, n, all});
  if (o.scaling) {
    MeshCase full{"liver_openhelp.stl", {}};
    if (Status s = load_data_mesh(full.name, full.mesh); !s) {
      err << "hemo bench collision: " << s.message() << "\n";
      return 1;
    }
    MeshCase fine{"liver_openhelp.stl subdivided", subdivide(full.mesh)};
    meshes.push_back(std::move(full));
    meshes.push_back(std::move(fine));
    for (std::size_t m : {std::size_t{3}, std::size_t{4}})
      for (std::size_t n : {100000, 1000000})
        cases.push_back({m, n, {DetectorKind::Reused, DetectorKind::Standalone, DetectorKind::Paper}});
  }

  std::vector<Row> rows;
  for (const Case& c : cases) {
    const SurfaceMesh& mesh = meshes[c.mesh].mesh;
    TissueSurface surface;
    (void)surface.set_mesh(mesh);
    const ParticleArrays p = blood_on_organ(mesh, c.particles, r);
    DetectSettings ds;
    ds.radius = r;
    ds.threads = o.threads;
    ds.max_displacement = 0.0f;  // known to the solver; computed here outside the timed calls
    for (std::size_t i = 0; i < p.size(); ++i)
      ds.max_displacement = std::max(ds.max_displacement, Vec3f(p.x[i] - p.px[i], p.y[i] - p.py[i], p.z[i] - p.pz[i]).norm());
    std::size_t reused_contacts = 0;
    std::vector<Contact> reused_set;
    for (DetectorKind kind : c.kinds) {
      ContactQuery q;
      std::vector<double> grid_t, det_t;
      std::vector<Contact> contacts;
      DetectStats st;
      const double start = omp_get_wtime();
      const double budget = kind == DetectorKind::Brute ? 0.0 : o.min_seconds;
      while (det_t.size() < (kind == DetectorKind::Brute ? 2u : 5u) || omp_get_wtime() - start < budget) {
        const double a = omp_get_wtime();
        if (Status s = q.build_grid(p, surface, h, kind, o.threads); !s) {
          err << "hemo bench collision: " << s.message() << "\n";
          return 1;
        }
        grid_t.push_back(1e3 * (omp_get_wtime() - a));
        st = DetectStats{};
        const double b = omp_get_wtime();
        (void)q.detect(kind, surface, ds, contacts, st);
        det_t.push_back(1e3 * (omp_get_wtime() - b));
        if (det_t.size() >= 2000) break;
      }
      Row row{c.particles, mesh.triangles.size(), meshes[c.mesh].name, kind, median(det_t), median(grid_t),
              contacts.size(), st.candidates, det_t.size(), 0};
      row.prepare_ms = st.prepare_ms;
      row.search_ms = st.search_ms;
      row.sort_ms = st.sort_ms;
      if (kind == DetectorKind::Reused) {
        reused_contacts = contacts.size();
        reused_set = contacts;
      } else if (kind == DetectorKind::Paper) {
        std::size_t found = 0;
        std::size_t k = 0;
        for (const Contact& pc : contacts) {  // both sorted by (particle, triangle)
          while (k < reused_set.size() && (reused_set[k].particle < pc.particle ||
                                           (reused_set[k].particle == pc.particle && reused_set[k].triangle < pc.triangle))) ++k;
          found += k < reused_set.size() && reused_set[k].particle == pc.particle && reused_set[k].triangle == pc.triangle;
        }
        row.missed = reused_contacts - found;
      } else if (contacts.size() != reused_contacts) {
        err << "hemo bench collision: " << detector_name(kind) << " found " << contacts.size()
            << " contacts, reused " << reused_contacts << ": the detectors disagree\n";
        return 1;
      }
      rows.push_back(row);
      err << "  " << c.particles << " x " << row.triangles << " " << detector_name(kind) << ": "
          << row.median_ms << " ms (" << row.calls << " calls)\n";
    }
  }

  if (o.json) {
    nlohmann::json j = nlohmann::json::array();
    for (const Row& r2 : rows) {
      nlohmann::json e{{"particles", r2.particles}, {"triangles", r2.triangles}, {"mesh", r2.mesh},
                       {"detector", std::string(detector_name(r2.kind))}, {"median_ms", r2.median_ms},
                       {"contacts", r2.contacts}, {"candidates", r2.candidates}, {"calls", r2.calls},
                       {"grid_build_ms", r2.grid_ms}, {"prepare_ms", r2.prepare_ms},
                       {"search_ms", r2.search_ms}, {"sort_ms", r2.sort_ms}};
      if (r2.kind == DetectorKind::Paper) e["missed_contacts"] = r2.missed;
      if (const PaperFigure* f = paper_figure(r2.particles, r2.triangles)) {
        const double ref = r2.kind == DetectorKind::Standalone ? f->conventional_ms : f->reused_ms;
        e["paper_ms"] = ref;
        e["speedup_vs_paper"] = ref / r2.median_ms;
      }
      j.push_back(e);
    }
    out << j.dump(2) << "\n";
    return 0;
  }
  out << "| particles | triangles | detector | median ms | NNPS grid ms | contacts | missed | paper ms | paper / ours | reused vs standalone |\n"
         "|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|\n";
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const Row& r2 = rows[k];
    const PaperFigure* f = paper_figure(r2.particles, r2.triangles);
    const double ref = f ? (r2.kind == DetectorKind::Standalone ? f->conventional_ms : r2.kind == DetectorKind::Reused ? f->reused_ms : 0) : 0;
    double vs = 0;
    if (r2.kind == DetectorKind::Reused)
      for (const Row& o2 : rows)
        if (o2.particles == r2.particles && o2.triangles == r2.triangles && o2.kind == DetectorKind::Standalone)
          vs = o2.median_ms / r2.median_ms;
    char line[512];
    std::snprintf(line, sizeof line, "| %zu | %zu | %s | %.4f | %s | %zu | %s | %s | %s | %s |\n", r2.particles,
                  r2.triangles, std::string(detector_name(r2.kind)).c_str(), r2.median_ms,
                  r2.kind == DetectorKind::Reused || r2.kind == DetectorKind::Paper ? std::to_string(r2.grid_ms).substr(0, 6).c_str() : "",
                  r2.contacts, r2.kind == DetectorKind::Paper ? std::to_string(r2.missed).c_str() : "",
                  ref > 0 ? std::to_string(ref).substr(0, 4).c_str() : "",
                  ref > 0 ? (std::to_string(ref / r2.median_ms).substr(0, 6) + "x").c_str() : "",
                  vs > 0 ? (std::to_string(vs).substr(0, 5) + "x faster").c_str() : "");
    out << line;
  }
  out << "\nPaper figures (Shi, Chen & Liao 2020) as given for 2,200 x 2,051 and 8,100 x 13,070; "
         "the paper's standalone figure is its conventional spatial-partition method.\n";
  return 0;
}

}  // namespace hemo::apps
