// Test support: scratch directories and running the project's programs as a user runs them.
// Header-only; tests that use it add tests/support's parent to their include path (every test
// has the repository root on it).
#ifndef KESTREL_TESTS_SUPPORT_COMMAND_H_
#define KESTREL_TESTS_SUPPORT_COMMAND_H_

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <random>
#include <string>

namespace kestrel::test_support {

// A fresh directory named after the running test, removed with everything in it at the end.
class ScratchDir {
 public:
  ScratchDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string(info->test_suite_name()) + "-" + info->name();
    for (char& c : name) c = (c == '/') ? '_' : c;
    path_ = std::filesystem::temp_directory_path() /
            ("kestrel-test-" + name + "-" + std::to_string(std::random_device()()));
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;

  std::string File(const std::string& name) const { return (path_ / name).string(); }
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

// A path for `name` in the system's temporary directory that no other test process uses: ctest
// runs the cases of one binary in parallel, each in its own process, and a fixed name there
// lets one case read what another is writing.
inline std::string ProcessTempPath(const std::string& name) {
  return ::testing::TempDir() + "kestrel-" + std::to_string(::getpid()) + "-" + name;
}

inline std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

struct CommandResult {
  int exit_code = -1;
  std::string out;
  std::string err;
  nlohmann::json json() const { return nlohmann::json::parse(out); }
};

// Runs a shell command line, capturing stdout and stderr through files in `dir`.
inline CommandResult RunCommand(const ScratchDir& dir, const std::string& command_line) {
  static int runs = 0;
  const std::string tag = std::to_string(runs++);
  const std::string out = dir.File("stdout" + tag), err = dir.File("stderr" + tag);
  const int status = std::system((command_line + " >'" + out + "' 2>'" + err + "'").c_str());
  CommandResult result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  result.out = ReadText(out);
  result.err = ReadText(err);
  return result;
}

// The path of a program the build put in its bin directory (ctest sets KESTREL_BIN_DIR).
inline std::string BinaryPath(const std::string& program) {
  const char* bin = std::getenv("KESTREL_BIN_DIR");
  EXPECT_NE(bin, nullptr) << "KESTREL_BIN_DIR is not set (run the test through ctest)";
  return std::string(bin != nullptr ? bin : ".") + "/" + program;
}

// `kestrel ARGS`, progress lines silenced.
inline CommandResult RunKestrel(const ScratchDir& dir, const std::string& args) {
  return RunCommand(dir, "KESTREL_QUIET=1 '" + BinaryPath("kestrel") + "' " + args);
}

}  // namespace kestrel::test_support

#endif  // KESTREL_TESTS_SUPPORT_COMMAND_H_
