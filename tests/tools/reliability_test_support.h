// For the reliability tests (crash safety, bad data): the `kestrel` command line as a child
// process the test can SIGKILL at any moment (tests/support/command.h runs commands to their
// end), and small real datasets and runs.
#ifndef KESTREL_TESTS_TOOLS_RELIABILITY_TEST_SUPPORT_H_
#define KESTREL_TESTS_TOOLS_RELIABILITY_TEST_SUPPORT_H_

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "tests/support/command.h"
#include "trainer/data/dataset.h"

extern char** environ;

namespace kestrel::testing {

inline std::string ReadFile(const std::filesystem::path& file) { return test_support::ReadText(file.string()); }

inline void WriteFile(const std::filesystem::path& file, const std::string& bytes) {
  std::filesystem::create_directories(file.parent_path());
  std::ofstream(file, std::ios::binary) << bytes;
}

// ARGS as one single-quoted shell word each, for test_support::RunKestrel.
inline std::string ShellWords(const std::vector<std::string>& args) {
  std::string line;
  for (const std::string& arg : args) {
    if (!line.empty()) line += ' ';
    line += '\'';
    for (char c : arg) line += c == '\'' ? std::string("'\\''") : std::string(1, c);
    line += '\'';
  }
  return line;
}

// `kestrel ARGS...` to its end (test_support::RunKestrel).
inline test_support::CommandResult Kestrel(const test_support::ScratchDir& dir, const std::vector<std::string>& args) {
  return test_support::RunKestrel(dir, ShellWords(args));
}

// The same, and how long it took.
struct TimedResult {
  test_support::CommandResult result;
  double seconds = 0;
};
inline TimedResult RunKestrelTimed(const test_support::ScratchDir& dir, const std::vector<std::string>& args) {
  const auto start = std::chrono::steady_clock::now();
  TimedResult timed{Kestrel(dir, args), 0};
  timed.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return timed;
}

inline std::vector<std::string> Concat(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// One `kestrel ARGS...` process with stdout and stderr going to files in `log_dir`.
class KestrelProcess {
 public:
  KestrelProcess(const std::vector<std::string>& args, const std::filesystem::path& log_dir, const std::string& name)
      : out_(log_dir / (name + ".out")), err_(log_dir / (name + ".err")) {
    const std::string binary = test_support::BinaryPath("kestrel");
    std::vector<std::string> argv_strings = {binary};
    argv_strings.insert(argv_strings.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (std::string& a : argv_strings) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, out_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&actions, 2, err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int error = posix_spawn(&pid_, binary.c_str(), &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (error != 0) {
      ADD_FAILURE() << "cannot start " << binary << ": " << std::strerror(error);
      pid_ = -1;
    }
    started_ = std::chrono::steady_clock::now();
  }
  ~KestrelProcess() {
    if (pid_ > 0 && !waited_) {
      ::kill(pid_, SIGKILL);
      Wait();
    }
  }
  KestrelProcess(const KestrelProcess&) = delete;
  KestrelProcess& operator=(const KestrelProcess&) = delete;

  // Waits for the end; true when it exited by itself (exit code in exit_code()).
  bool Wait() {
    if (pid_ <= 0) return false;
    if (!waited_) {
      while (::waitpid(pid_, &status_, 0) < 0 && errno == EINTR) {
      }
      waited_ = true;
      seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
    }
    return WIFEXITED(status_);
  }
  // SIGKILL now; true when the signal ended it (false: it had already exited by itself).
  bool Kill() {
    if (pid_ <= 0) return false;
    ::kill(pid_, SIGKILL);
    return !Wait() && WIFSIGNALED(status_) && WTERMSIG(status_) == SIGKILL;
  }
  int exit_code() const { return waited_ && WIFEXITED(status_) ? WEXITSTATUS(status_) : -1; }
  double seconds() const { return seconds_; }
  std::string out() const { return ReadFile(out_); }
  std::string err() const { return ReadFile(err_); }

 private:
  std::filesystem::path out_, err_;
  pid_t pid_ = -1;
  int status_ = 0;
  bool waited_ = false;
  double seconds_ = 0;
  std::chrono::steady_clock::time_point started_;
};

// ---- real data and runs ----

inline const data::Dataset& KitchenTrainSplit() {
  static const data::Dataset kitchen = [] {
    const char* shared = std::getenv("KESTREL_SHARED_DATA");
    if (shared == nullptr) throw std::runtime_error("KESTREL_SHARED_DATA is not set (run through ctest)");
    return data::LoadDataset(std::filesystem::path(shared) / "7scenes-redkitchen", data::Split::kTrain);
  }();
  return kitchen;
}

// A pose-list line for redkitchen seq-01 frame `index`, with `image` in place of its own image
// when given.
inline std::string PoseLine(size_t index, const std::filesystem::path& image = {}) {
  const data::FrameRecord& f = KitchenTrainSplit().frames.at(index);
  const Eigen::Quaterniond& q = f.pose.orientation;
  std::ostringstream line;
  line.precision(17);
  line << (image.empty() ? std::filesystem::absolute(f.image) : image).string() << " " << f.pose.position.x() << " "
       << f.pose.position.y() << " " << f.pose.position.z() << " " << q.w() << " " << q.x() << " " << q.y() << " "
       << q.z() << "\n";
  return line.str();
}

// A pose list of real frames (absolute image paths): redkitchen seq-01 frames [first, first + count).
inline void WritePoseList(const std::filesystem::path& file, size_t first, size_t count) {
  std::string list;
  for (size_t i = first; i < first + count; ++i) list += PoseLine(i);
  WriteFile(file, list);
}

// 24 training frames, 8 test frames, as a pose list in `dir`.
inline std::filesystem::path WriteKitchenDataset(const std::filesystem::path& dir) {
  WritePoseList(dir / "poses_train.txt", 0, 24);
  WritePoseList(dir / "poses_test.txt", 200, 8);
  return dir;
}

// A tiny network that trains in seconds on one thread, deterministically (so a resumed run can
// equal an uninterrupted one bit for bit), with a checkpoint every 2 of its 36 steps.
inline std::vector<std::string> TinyTrainFlags(const std::filesystem::path& data) {
  return {"--data",
          data.string(),
          "--width",
          "0.25",
          "--input-size",
          "64",
          "--fc-features",
          "64",
          "--dropout",
          "0",
          "--batch",
          "4",
          "--epochs",
          "6",
          "--lr",
          "1e-3",
          "--seed",
          "3",
          "--threads",
          "1",
          "--workers",
          "1",
          "--checkpoint-every",
          "2"};
}

// A run of the tiny network trained for 4 steps on `data` (a checkpoint to export, not a good network).
inline std::filesystem::path TrainShortRun(const std::filesystem::path& data, const test_support::ScratchDir& dir) {
  const std::filesystem::path run = dir.path() / "run";
  const test_support::CommandResult r = test_support::RunKestrel(
      dir, ShellWords(Concat(Concat({"train", "--out", run.string()}, TinyTrainFlags(data)), {"--max-steps", "4"})));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return run;
}

}  // namespace kestrel::testing

#endif  // KESTREL_TESTS_TOOLS_RELIABILITY_TEST_SUPPORT_H_
