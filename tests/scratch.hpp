#pragma once
// The tests' scratch files: one folder per test process in the system's temporary folder, named
// by the process id and removed when the process ends (ctest runs every test in a process of its
// own), so that test runs leave nothing behind. Each test file keeps to a subfolder of its own.
#include <unistd.h>

#include <filesystem>
#include <string>
#include <system_error>

namespace hemo::test {

inline std::filesystem::path scratch_dir(const std::string& subfolder) {
  struct Folder {
    std::filesystem::path path;
    ~Folder() {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    }
  };
  static const Folder folder{std::filesystem::temp_directory_path() / ("hemo_tests_" + std::to_string(::getpid()))};
  const std::filesystem::path d = folder.path / subfolder;
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace hemo::test
