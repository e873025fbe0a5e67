// A progress line for long work (training, export, rendering, benchmarks), on stderr.
//
// On a terminal it redraws one line ("label  [#####.....]  42/100  3.1 it/s  ETA 0:18  extra");
// otherwise (logs, CI) it prints a plain line at most every `log_interval_s` seconds, so a
// captured log stays readable.
#ifndef KESTREL_TRAINER_UTIL_PROGRESS_H_
#define KESTREL_TRAINER_UTIL_PROGRESS_H_

#include <chrono>
#include <cstdint>
#include <string>

namespace kestrel::util {

class Progress {
 public:
  Progress(std::string label, int64_t total, std::string unit = "it", double log_interval_s = 5.0);
  ~Progress();  // finishes the line if Finish() was not called

  // Reports that `done` of `total` items are finished; `extra` is shown at the end (loss, ...).
  void Update(int64_t done, const std::string& extra = "");
  void Finish(const std::string& extra = "");
  double ElapsedSeconds() const;

  // Set KESTREL_QUIET=1 in the environment to silence every progress line (tests do).
  static bool Enabled();

 private:
  void Print(bool final_line);

  std::string label_;
  std::string unit_;
  int64_t total_;
  int64_t done_ = 0;
  std::string extra_;
  double log_interval_s_;
  bool tty_;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_print_;
};

}  // namespace kestrel::util

#endif  // KESTREL_TRAINER_UTIL_PROGRESS_H_
