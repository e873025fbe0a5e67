#include "trainer/util/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>

namespace kestrel::util {
namespace {

std::string FormatDuration(double seconds) {
  if (seconds < 0 || seconds > 1e7) return "--:--";
  const auto s = static_cast<int64_t>(seconds + 0.5);
  char buffer[32];
  if (s >= 3600) {
    std::snprintf(buffer, sizeof(buffer), "%lld:%02lld:%02lld", static_cast<long long>(s / 3600),
                  static_cast<long long>(s / 60 % 60), static_cast<long long>(s % 60));
  } else {
    std::snprintf(buffer, sizeof(buffer), "%lld:%02lld", static_cast<long long>(s / 60),
                  static_cast<long long>(s % 60));
  }
  return buffer;
}

}  // namespace

bool Progress::Enabled() {
  const char* quiet = std::getenv("KESTREL_QUIET");
  return quiet == nullptr || quiet[0] == '\0' || quiet[0] == '0';
}

Progress::Progress(std::string label, int64_t total, std::string unit, double log_interval_s)
    : label_(std::move(label)),
      unit_(std::move(unit)),
      total_(total),
      log_interval_s_(log_interval_s),
      tty_(isatty(STDERR_FILENO) != 0),
      start_(std::chrono::steady_clock::now()),
      last_print_(start_) {}

Progress::~Progress() {
  if (!finished_) Finish(extra_);
}

double Progress::ElapsedSeconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void Progress::Update(int64_t done, const std::string& extra) {
  done_ = done;
  extra_ = extra;
  const auto now = std::chrono::steady_clock::now();
  const double since_print = std::chrono::duration<double>(now - last_print_).count();
  if (since_print < (tty_ ? 0.1 : log_interval_s_)) return;
  last_print_ = now;
  Print(false);
}

void Progress::Finish(const std::string& extra) {
  if (finished_) return;
  finished_ = true;
  extra_ = extra;
  if (total_ > 0 && done_ < total_) done_ = total_;
  Print(true);
}

void Progress::Print(bool final_line) {
  if (!Enabled()) return;
  const double elapsed = ElapsedSeconds();
  const double rate = elapsed > 0 ? done_ / elapsed : 0.0;
  std::string line = label_ + "  ";
  if (total_ > 0) {
    constexpr int kBarWidth = 24;
    const int filled = static_cast<int>(kBarWidth * std::min<int64_t>(done_, total_) / total_);
    line += "[" + std::string(filled, '#') + std::string(kBarWidth - filled, '.') + "]  ";
    line += std::to_string(done_) + "/" + std::to_string(total_);
  } else {
    line += std::to_string(done_);
  }
  char buffer[96];
  std::snprintf(buffer, sizeof(buffer), "  %.1f %s/s", rate, unit_.c_str());
  line += buffer;
  if (final_line) {
    line += "  done in " + FormatDuration(elapsed);
  } else if (total_ > 0 && rate > 0) {
    line += "  ETA " + FormatDuration((total_ - done_) / rate);
  }
  if (!extra_.empty()) line += "  " + extra_;
  if (tty_) {
    std::fprintf(stderr, "\r\033[K%s%s", line.c_str(), final_line ? "\n" : "");
  } else {
    std::fprintf(stderr, "%s\n", line.c_str());
  }
  std::fflush(stderr);
}

}  // namespace kestrel::util
