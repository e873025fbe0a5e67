#include "firmware-sim/stack_meter.h"

#include <cstdint>
#include <cstring>

namespace kestrel::fwsim {
namespace {

// The painted area. Its top lies just below the caller's stack pointer (above it there are only
// the painting function's saved registers, or on x86 its return address), where the next call's
// frame begins. (__builtin_frame_address is no substitute: on AArch64 the frame record sits at
// the bottom of a frame, below its locals.)
uintptr_t g_painted_low = 0;

}  // namespace

bool StackMeter::Available() {
#if defined(__SANITIZE_ADDRESS__)
  return false;
#else
  return true;
#endif
}

__attribute__((noinline)) void StackMeter::Paint() {
  unsigned char area[kPaintBytes];
  std::memset(area, kPattern, sizeof(area));
  // The memset must happen although `area` is dead afterwards.
  asm volatile("" : : "r"(area) : "memory");
  g_painted_low = reinterpret_cast<uintptr_t>(area);
}

__attribute__((noinline)) size_t StackMeter::Used() {
  if (g_painted_low == 0) return 0;
  // Lowest to highest, a word at a time: the first byte that lost the pattern is the deepest
  // one written.
  uint64_t pattern_word;
  std::memset(&pattern_word, kPattern, sizeof(pattern_word));
  const uintptr_t end = g_painted_low + kPaintBytes;
  uintptr_t p = g_painted_low;
  while (p % sizeof(uint64_t) != 0 && *reinterpret_cast<const unsigned char*>(p) == kPattern) ++p;
  if (p % sizeof(uint64_t) == 0) {
    while (p + sizeof(uint64_t) <= end && *reinterpret_cast<const uint64_t*>(p) == pattern_word) p += sizeof(uint64_t);
    while (p < end && *reinterpret_cast<const unsigned char*>(p) == kPattern) ++p;
  }
  return static_cast<size_t>(end - p);
}

}  // namespace kestrel::fwsim
