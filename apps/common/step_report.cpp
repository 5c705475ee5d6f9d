#include "step_report.hpp"

#include <algorithm>
#include <sstream>

namespace hemo::apps {

std::string describe_step_limits(const std::array<int, kStepLimits>& steps) {
  std::array<int, kStepLimits> order;
  for (int k = 0; k < kStepLimits; ++k) order[k] = k;
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return steps[a] > steps[b]; });
  std::string text;
  for (int k : order)
    if (steps[k] > 0)
      text += (text.empty() ? "" : ", ") + std::string(step_limit_name(static_cast<StepLimit>(k))) + " " +
              std::to_string(steps[k]);
  return text.empty() ? "none" : text;
}

nlohmann::json step_limits_json(const std::array<int, kStepLimits>& steps) {
  nlohmann::json limits;
  for (int k = 0; k < kStepLimits; ++k) limits[step_limit_name(static_cast<StepLimit>(k))] = steps[k];
  return limits;
}

std::string step_phases_line(const SimulationStepStats& total) {
  const double steps = std::max(1, total.steps);
  const StepStats& f = total.fluid;
  std::ostringstream line;
  line << "  per step (ms)    total " << total.total_ms() / steps << ": grid " << f.grid_ms / steps << ", neighbours "
       << f.neighbor_ms / steps << ", boundary " << f.boundary.ms / steps << ", density " << f.density_ms / steps
       << ", forces " << f.force_ms / steps << ", pressure " << f.pressure_ms / steps << ", integrate "
       << f.integrate_ms / steps << ", collision " << total.detect_ms / steps << ", response "
       << total.response_ms / steps << "\n";
  return line.str();
}

}  // namespace hemo::apps
