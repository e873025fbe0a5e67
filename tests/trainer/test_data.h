// Helpers shared by the trainer tests: the real data folder and scratch folders.
#ifndef KESTREL_TESTS_TRAINER_TEST_DATA_H_
#define KESTREL_TESTS_TRAINER_TEST_DATA_H_

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

namespace kestrel::testing {

// ../shared/data, as KESTREL_SHARED_DATA names it (kestrel_add_gtest sets it).
inline std::filesystem::path SharedData() {
  const char* dir = std::getenv("KESTREL_SHARED_DATA");
  if (dir == nullptr || !std::filesystem::is_directory(dir)) {
    ADD_FAILURE() << "KESTREL_SHARED_DATA does not name the shared data folder";
    return {};
  }
  return dir;
}

// A fresh folder under the system's temporary directory, removed with the object.
class ScratchDir {
 public:
  ScratchDir() {
    std::random_device device;
    path_ = std::filesystem::temp_directory_path() / ("kestrel-test-" + std::to_string(device()));
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;

  const std::filesystem::path& path() const { return path_; }

  // Writes `text` to path() / relative (creating folders) and returns the full path.
  std::filesystem::path Write(const std::string& relative, const std::string& text) const {
    const std::filesystem::path file = path_ / relative;
    std::filesystem::create_directories(file.parent_path());
    std::ofstream(file, std::ios::binary) << text;
    return file;
  }

 private:
  std::filesystem::path path_;
};

}  // namespace kestrel::testing

#endif  // KESTREL_TESTS_TRAINER_TEST_DATA_H_
