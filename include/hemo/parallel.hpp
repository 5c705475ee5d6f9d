#pragma once
#include <cstddef>

/// Thread-count plumbing. Hemo never changes OpenMP's global state: every parallel region takes
/// its thread count from the settings of the object that runs it.
///
/// A request > 0 is honoured exactly (that is how tests pin 1 or 2 threads). A request of 0 means
/// "default": OpenMP's own default (OMP_NUM_THREADS, else the CPUs this process may run on),
/// capped by the container's CPU quota (cgroup cpu.max), because a process limited to 2 CPUs on a
/// 64-CPU host that starts 64 threads spends its time in barriers. Small loops run on one thread
/// (`threads_for`): a fork/join costs microseconds on an idle machine and a scheduler quantum on
/// a loaded one, more than a few hundred particles' worth of work.
namespace hemo {

/// Items of work (particles, samples) per thread below which a default-threaded loop does not
/// split further.
inline constexpr std::size_t kMinWorkPerThread = 1024;

/// A per-thread object (e.g. a growing output vector) on cache lines of its own: two threads'
/// vector headers in one line would bounce it between cores at every push_back.
template <class T>
struct alignas(64) CacheAligned : T {};

/// Threads for a request: requested if > 0, else the default described above.
int resolve_threads(int requested);

/// Threads for a loop over `work` items: requested if > 0, else the default, but no more than
/// one per kMinWorkPerThread items (at least one).
int threads_for(int requested, std::size_t work);

/// CPUs allowed by the cgroup CPU quota (v2 cpu.max or v1 cfs quota), rounded up; 0 if none.
int cgroup_cpu_limit();

}  // namespace hemo
