// Compiled with the AVX-512 VNNI flags on x86-64 (bench/CMakeLists.txt); run only where CPUID
// says the CPU has them.
#include "bench/int8_peak.h"

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <thread>
#include <vector>

namespace kestrel::bench {
namespace {

#if defined(__x86_64__)
// 24 independent vpdpbusd zmm per iteration (64 multiply-adds each): enough chains to cover the
// instruction's latency at two per cycle. Inline assembly so that the compiler can neither
// spill the accumulators nor drop the unused results.
constexpr int64_t kMacsPerIteration = 24 * 64;
void DotProductLoop(int64_t iterations) {
#define KESTREL_DOT(r) "vpdpbusd %%zmm30, %%zmm31, %%zmm" #r "\n\t"
  __asm__ volatile(
      "vpxord %%zmm30, %%zmm30, %%zmm30\n\t"
      "vpxord %%zmm31, %%zmm31, %%zmm31\n\t"
      "1:\n\t" KESTREL_DOT(0) KESTREL_DOT(1) KESTREL_DOT(2) KESTREL_DOT(3) KESTREL_DOT(4) KESTREL_DOT(5)
          KESTREL_DOT(6) KESTREL_DOT(7) KESTREL_DOT(8) KESTREL_DOT(9) KESTREL_DOT(10) KESTREL_DOT(11)
              KESTREL_DOT(12) KESTREL_DOT(13) KESTREL_DOT(14) KESTREL_DOT(15) KESTREL_DOT(16) KESTREL_DOT(17)
                  KESTREL_DOT(18) KESTREL_DOT(19) KESTREL_DOT(20) KESTREL_DOT(21) KESTREL_DOT(22) KESTREL_DOT(23)
      "dec %0\n\t"
      "jnz 1b\n\t"
      : "+r"(iterations)
      :
      : "cc", "xmm0", "xmm1", "xmm2", "xmm3", "xmm4", "xmm5", "xmm6", "xmm7", "xmm8", "xmm9", "xmm10", "xmm11",
        "xmm12", "xmm13", "xmm14", "xmm15", "xmm16", "xmm17", "xmm18", "xmm19", "xmm20", "xmm21", "xmm22", "xmm23",
        "xmm30", "xmm31");
#undef KESTREL_DOT
}
#endif

// Seconds for `iterations` iterations on each of `threads` threads started together.
double TimeLoop(int threads, int64_t iterations, void (*loop)(int64_t)) {
  const auto start = std::chrono::steady_clock::now();
  std::vector<std::thread> others;
  for (int t = 1; t < threads; ++t) others.emplace_back(loop, iterations);
  loop(iterations);
  for (std::thread& t : others) t.join();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

PeakResult MeasureVnniPeak(int threads, double seconds, int repeats) {
  PeakResult result;
#if defined(__x86_64__)
  __builtin_cpu_init();
  if (!__builtin_cpu_supports("avx512vnni") || !__builtin_cpu_supports("avx512f")) return result;
  result.instruction = "vpdpbusd zmm (AVX-512 VNNI)";
  // Calibrate the iteration count to about `seconds` per run.
  int64_t iterations = 1 << 16;
  while (TimeLoop(1, iterations, DotProductLoop) < seconds / 4) iterations *= 2;
  iterations = static_cast<int64_t>(iterations * (seconds / TimeLoop(1, iterations, DotProductLoop)));
  std::vector<double> rates;
  for (int r = 0; r < repeats; ++r) {
    const double t = TimeLoop(threads, iterations, DotProductLoop);
    rates.push_back(double(iterations) * kMacsPerIteration * threads / t / 1e9);
  }
  std::sort(rates.begin(), rates.end());
  result.gmacs_per_second = rates[rates.size() / 2];
#else
  (void)threads;
  (void)seconds;
  (void)repeats;
#endif
  return result;
}

}  // namespace kestrel::bench
