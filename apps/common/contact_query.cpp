#include "contact_query.hpp"

#include <omp.h>

namespace hemo::apps {

Status ContactQuery::build_grid(const ParticleArrays& p, const TissueSurface& surface, float support,
                                DetectorKind kind, int threads) {
  GridSettings gs;
  gs.cell_size = kind == DetectorKind::Paper ? paper_cell_size(support, surface) : support;
  gs.threads = threads;
  const double t0 = omp_get_wtime();
  if (Status s = grid_.build(p.x.data(), p.y.data(), p.z.data(), p.size(), gs); !s) return s;
  const std::size_t n = p.size();
  sorted_.resize(6 * n);
  const std::vector<float>* src[6] = {&p.px, &p.py, &p.pz, &p.x, &p.y, &p.z};
  for (int f = 0; f < 6; ++f)
    for (std::size_t k = 0; k < n; ++k) sorted_[f * n + k] = (*src[f])[grid_.order()[k]];
  grid_ms_ = 1e3 * (omp_get_wtime() - t0);
  paths_ = {sorted_.data(), sorted_.data() + n, sorted_.data() + 2 * n,
            sorted_.data() + 3 * n, sorted_.data() + 4 * n, sorted_.data() + 5 * n, n};
  return {};
}

Status ContactQuery::detect(DetectorKind kind, const TissueSurface& surface, const DetectSettings& s,
                            std::vector<Contact>& contacts, DetectStats& stats) {
  auto& d = detectors_[static_cast<int>(kind)];
  if (!d) d = make_detector(kind);
  return d->detect(grid_, paths_, surface, s, contacts, stats);
}

}  // namespace hemo::apps
