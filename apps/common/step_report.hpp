#pragma once
/// The per-step figures every command that steps a Simulation reports (run, demo, bench realtime),
/// in one form for the text summaries and one for the JSON ones.
#include <array>
#include <string>

#include <nlohmann/json.hpp>

#include "hemo/simulation.hpp"

namespace hemo::apps {

/// Steps by the bound that set their length (StepStats::limited_by), largest first, zeros left out:
/// "max_time_step 553, caller 1" ("none" without steps).
std::string describe_step_limits(const std::array<int, kStepLimits>& steps);
/// The same as an object of every bound's name and count (zeros too): {"max_time_step": 553, ...}.
nlohmann::json step_limits_json(const std::array<int, kStepLimits>& steps);
/// The summary line "  per step (ms)    total T: grid G, neighbours ..., response R\n": each
/// phase's time over the steps of `total`.
std::string step_phases_line(const SimulationStepStats& total);

}  // namespace hemo::apps
