// Summaries of per-frame times for the benchmark tools (kestrel bench, bench/peers).
#ifndef KESTREL_TOOLS_HOST_TIMING_H_
#define KESTREL_TOOLS_HOST_TIMING_H_

#include <cstdint>
#include <vector>

namespace kestrel::host {

struct TimingSummary {
  int64_t count = 0;
  double median_ms = 0;
  double p99_ms = 0;  // nearest rank: the smallest time at least 99% of the frames do not exceed
  double mean_ms = 0;
  double min_ms = 0;
  double max_ms = 0;
};

// Throws std::invalid_argument for an empty list.
TimingSummary Summarize(std::vector<double> ms);

// Milliseconds on the steady clock since an arbitrary epoch.
double NowMs();

}  // namespace kestrel::host

#endif  // KESTREL_TOOLS_HOST_TIMING_H_
