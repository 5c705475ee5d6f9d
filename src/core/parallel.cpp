#include "hemo/parallel.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <string>

namespace hemo {
namespace {

int quota_cpus(double quota, double period) {
  if (!(quota > 0) || !(period > 0)) return 0;
  return std::max(1, static_cast<int>(std::ceil(quota / period - 1e-9)));
}

int read_cgroup_limit() {
  {  // cgroup v2: "max 100000" or "200000 100000"
    std::ifstream f("/sys/fs/cgroup/cpu.max");
    std::string quota;
    double period = 0;
    if (f >> quota >> period) {
      if (quota == "max") return 0;
      try {
        return quota_cpus(std::stod(quota), period);
      } catch (...) {
        return 0;
      }
    }
  }
  std::ifstream q("/sys/fs/cgroup/cpu/cpu.cfs_quota_us"), p("/sys/fs/cgroup/cpu/cpu.cfs_period_us");
  double quota = -1, period = 0;
  if (q >> quota && p >> period) return quota_cpus(quota, period);  // quota -1 = unlimited
  return 0;
}

int default_threads() {
  static const int threads = [] {
    const int omp = std::max(1, omp_get_max_threads());
    const int limit = cgroup_cpu_limit();
    return limit > 0 ? std::min(omp, limit) : omp;
  }();
  return threads;
}

}  // namespace

int cgroup_cpu_limit() {
  static const int limit = read_cgroup_limit();
  return limit;
}

int resolve_threads(int requested) { return requested > 0 ? requested : default_threads(); }

int threads_for(int requested, std::size_t work) {
  if (requested > 0) return requested;
  const std::size_t most = std::max<std::size_t>(1, work / kMinWorkPerThread);
  return static_cast<int>(std::min<std::size_t>(default_threads(), most));
}

}  // namespace hemo
