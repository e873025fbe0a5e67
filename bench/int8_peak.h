// The machine's int8 multiply-add peak: a tight loop of independent dot-product instructions
// (no loads, no dependencies beyond each accumulator's own chain), so that kernel throughput can
// be stated as a fraction of what the core can do.
#ifndef KESTREL_BENCH_INT8_PEAK_H_
#define KESTREL_BENCH_INT8_PEAK_H_

#include <string>

namespace kestrel::bench {

struct PeakResult {
  std::string instruction;      // e.g. "vpdpbusd zmm"; empty when the CPU has none this code knows
  double gmacs_per_second = 0;  // int8 multiply-adds per second, all threads together, / 1e9
};

// Runs the loop on `threads` threads at once for about `seconds`, `repeats` times, and returns
// the median throughput.
PeakResult MeasureVnniPeak(int threads, double seconds, int repeats);

}  // namespace kestrel::bench

#endif  // KESTREL_BENCH_INT8_PEAK_H_
