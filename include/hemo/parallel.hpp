#pragma once
/// Thread-count plumbing. Hemo never changes OpenMP's global state: every parallel region takes
/// its thread count from the settings of the object that runs it (0 = OpenMP's default).
namespace hemo {
int resolve_threads(int requested);
}  // namespace hemo
