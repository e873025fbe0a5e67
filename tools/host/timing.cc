#include "tools/host/timing.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace kestrel::host {

TimingSummary Summarize(std::vector<double> ms) {
  if (ms.empty()) throw std::invalid_argument("timing summary of no frames");
  std::sort(ms.begin(), ms.end());
  const size_t n = ms.size();
  TimingSummary s;
  s.count = static_cast<int64_t>(n);
  s.median_ms = n % 2 == 1 ? ms[n / 2] : 0.5 * (ms[n / 2 - 1] + ms[n / 2]);
  const size_t rank = static_cast<size_t>(std::ceil(0.99 * double(n)));  // 1-based
  s.p99_ms = ms[std::max<size_t>(rank, 1) - 1];
  s.mean_ms = std::accumulate(ms.begin(), ms.end(), 0.0) / double(n);
  s.min_ms = ms.front();
  s.max_ms = ms.back();
  return s;
}

double NowMs() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace kestrel::host
