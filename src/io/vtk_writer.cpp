#include <array>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>

#include "hemo/io.hpp"

namespace hemo {
namespace {

/// Builds a VTK XML file with raw appended data: each array is [uint64 byte count][bytes].
class AppendedWriter {
 public:
  /// Declares a DataArray and queues its bytes; returns the XML element.
  std::string array(const std::string& type, const std::string& name, int components,
                    const void* data, std::size_t bytes) {
    std::ostringstream x;
    x << "<DataArray type=\"" << type << "\" Name=\"" << name << "\" NumberOfComponents=\""
      << components << "\" format=\"appended\" offset=\"" << blob_.size() << "\"/>\n";
    const std::uint64_t n = bytes;
    append(&n, sizeof n);
    append(data, bytes);
    return x.str();
  }
  Status write(const std::filesystem::path& path, const std::string& body) const {
    std::ofstream f(path, std::ios::binary);
    if (!f) return Status::error("cannot open '" + path.string() + "' for writing");
    f << "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" "
         "byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<PolyData>\n"
      << body << "</PolyData>\n<AppendedData encoding=\"raw\">\n_";
    f.write(blob_.data(), static_cast<std::streamsize>(blob_.size()));
    f << "\n</AppendedData>\n</VTKFile>\n";
    if (!f) return Status::error("write failed for '" + path.string() + "'");
    return {};
  }

 private:
  void append(const void* p, std::size_t n) {
    const char* c = static_cast<const char*>(p);
    blob_.insert(blob_.end(), c, c + n);
  }
  std::vector<char> blob_;
};

}  // namespace

Status write_particles_vtp(const std::filesystem::path& path, const ParticleSet& ps) {
  const std::size_t n = ps.size();
  std::vector<float> pts(3 * n), vel(3 * n);
  for (std::size_t i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) {
      pts[3 * i + a] = ps.get(static_cast<Field>(static_cast<int>(Field::X) + a), i);
      vel[3 * i + a] = ps.get(static_cast<Field>(static_cast<int>(Field::VX) + a), i);
    }
  std::vector<std::int64_t> conn(n), offs(n);
  for (std::size_t i = 0; i < n; ++i) {
    conn[i] = static_cast<std::int64_t>(i);
    offs[i] = static_cast<std::int64_t>(i + 1);
  }
  AppendedWriter w;
  std::ostringstream b;
  b << "<Piece NumberOfPoints=\"" << n << "\" NumberOfVerts=\"" << n << "\">\n<Points>\n"
    << w.array("Float32", "position", 3, pts.data(), pts.size() * 4) << "</Points>\n<Verts>\n"
    << w.array("Int64", "connectivity", 1, conn.data(), n * 8)
    << w.array("Int64", "offsets", 1, offs.data(), n * 8) << "</Verts>\n<PointData>\n"
    << w.array("Float32", "velocity", 3, vel.data(), vel.size() * 4)
    << w.array("UInt32", "id", 1, ps.ids(), n * 4);
  for (std::size_t f = 0; f < kFieldCount; ++f) {
    const Field fld = static_cast<Field>(f);
    b << w.array("Float32", std::string(field_name(fld)), 1, ps.data(fld), n * 4);
  }
  b << "</PointData>\n</Piece>\n";
  return w.write(path, b.str());
}

Status write_surface_vtp(const std::filesystem::path& path, std::span<const Vec3f> vertices,
                         std::span<const std::array<std::uint32_t, 3>> triangles) {
  std::vector<float> pts(3 * vertices.size());
  for (std::size_t i = 0; i < vertices.size(); ++i)
    for (int a = 0; a < 3; ++a) pts[3 * i + a] = vertices[i][a];
  std::vector<std::int64_t> conn(3 * triangles.size()), offs(triangles.size());
  for (std::size_t t = 0; t < triangles.size(); ++t) {
    for (int a = 0; a < 3; ++a) conn[3 * t + a] = triangles[t][a];
    offs[t] = static_cast<std::int64_t>(3 * (t + 1));
  }
  AppendedWriter w;
  std::ostringstream b;
  b << "<Piece NumberOfPoints=\"" << vertices.size() << "\" NumberOfPolys=\"" << triangles.size()
    << "\">\n<Points>\n" << w.array("Float32", "position", 3, pts.data(), pts.size() * 4)
    << "</Points>\n<Polys>\n" << w.array("Int64", "connectivity", 1, conn.data(), conn.size() * 8)
    << w.array("Int64", "offsets", 1, offs.data(), offs.size() * 8) << "</Polys>\n</Piece>\n";
  return w.write(path, b.str());
}

void PvdSeries::add(double time, const std::string& file, int part) {
  entries_.push_back({time, file, part});
}

Status PvdSeries::write(const std::filesystem::path& path) const {
  std::ofstream f(path);
  if (!f) return Status::error("cannot open '" + path.string() + "' for writing");
  f << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n";
  for (const Entry& e : entries_)
    f << "  <DataSet timestep=\"" << e.time << "\" part=\"" << e.part << "\" file=\"" << e.file
      << "\"/>\n";
  f << "</Collection>\n</VTKFile>\n";
  if (!f) return Status::error("write failed for '" + path.string() + "'");
  return {};
}

Status prepare_output_dir(const std::filesystem::path& dir, bool overwrite) {
  std::error_code ec;
  if (std::filesystem::exists(dir, ec)) {
    if (!std::filesystem::is_directory(dir, ec))
      return Status::error("output path '" + dir.string() + "' exists and is not a folder");
    if (!std::filesystem::is_empty(dir, ec) && !overwrite)
      return Status::error("output folder '" + dir.string() +
                           "' is not empty; choose another or pass --overwrite to replace its files");
    return {};
  }
  std::filesystem::create_directories(dir, ec);
  if (ec) return Status::error("cannot create output folder '" + dir.string() + "': " + ec.message());
  return {};
}

}  // namespace hemo
