#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "hemo/io.hpp"

using namespace hemo;
namespace fs = std::filesystem;

namespace {
fs::path temp_dir(const std::string& name) {
  fs::path p = fs::temp_directory_path() / ("hemo_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p;
}
std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}
}  // namespace

TEST(Io, ParticlesVtpHasEveryFieldAndTheRightSizes) {
  ParticleSet ps;
  for (int i = 0; i < 7; ++i) ps.add(Vec3f(i, 0, 0), Vec3f(0, i, 0), 1.0f);
  const fs::path dir = temp_dir("vtp");
  fs::create_directories(dir);
  ASSERT_TRUE(write_particles_vtp(dir / "p.vtp", ps).ok());
  const std::string s = slurp(dir / "p.vtp");
  EXPECT_NE(s.find("NumberOfPoints=\"7\""), std::string::npos);
  for (std::size_t f = 0; f < kFieldCount; ++f)
    EXPECT_NE(s.find("Name=\"" + std::string(field_name(static_cast<Field>(f))) + "\""), std::string::npos);
  EXPECT_NE(s.find("Name=\"velocity\" NumberOfComponents=\"3\""), std::string::npos);
  // Size: header + appended blobs (each with an 8-byte count) + trailer.
  const std::size_t blobs = (8 + 7 * 12) * 2 + (8 + 7 * 8) * 2 + (8 + 7 * 4) * (1 + kFieldCount);
  const std::size_t start = s.find("<AppendedData encoding=\"raw\">\n_") + 31;
  EXPECT_EQ(s.find("\n</AppendedData>", start), start + blobs);
  fs::remove_all(dir);
}

TEST(Io, OutputFolderIsNeverOverwrittenWithoutAsking) {
  const fs::path dir = temp_dir("outdir");
  ASSERT_TRUE(prepare_output_dir(dir, false).ok());  // creates it
  ASSERT_TRUE(fs::is_directory(dir));
  ASSERT_TRUE(prepare_output_dir(dir, false).ok());  // empty: fine
  { std::ofstream(dir / "user_file.txt") << "precious"; }
  Status s = prepare_output_dir(dir, false);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("--overwrite"), std::string::npos);
  EXPECT_TRUE(prepare_output_dir(dir, true).ok());
  EXPECT_EQ(slurp(dir / "user_file.txt"), "precious");
  { std::ofstream(dir / "plain_file") << "x"; }
  EXPECT_FALSE(prepare_output_dir(dir / "plain_file", true).ok());
  fs::remove_all(dir);
}
