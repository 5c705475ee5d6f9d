#pragma once
/// Output for ParaView: XML PolyData (.vtp, raw appended binary) frames and a .pvd time series.
#include <filesystem>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "hemo/particles.hpp"
#include "hemo/status.hpp"
#include "hemo/types.hpp"

namespace hemo {

/// Particles as points with every Field as a point-data array, plus "velocity" (3 components)
/// and the stable "id".
Status write_particles_vtp(const std::filesystem::path& path, const ParticleSet& particles);

/// A triangle surface: vertices (m) and triangles (vertex indices).
Status write_surface_vtp(const std::filesystem::path& path, std::span<const Vec3f> vertices,
                         std::span<const std::array<std::uint32_t, 3>> triangles);

/// Collects (time, file) entries and writes a ParaView .pvd collection of them.
class PvdSeries {
 public:
  void add(double time, const std::string& relative_file, int part = 0);
  Status write(const std::filesystem::path& path) const;

 private:
  struct Entry {
    double time;
    std::string file;
    int part;
  };
  std::vector<Entry> entries_;
};

/// Prepares an output folder: creates it; refuses a non-empty one unless overwrite is true, so a
/// user's files are never replaced without asking.
Status prepare_output_dir(const std::filesystem::path& dir, bool overwrite);

}  // namespace hemo
