#include "firmware-sim/stack_meter.h"

#include <cstdint>
#include <cstring>

namespace kestrel::fwsim {
namespace {

// Lowest painted address and the painting frame's own address (the caller's stack pointer
// less the return address and saved frame pointer).
uintptr_t g_painted_low = 0;
uintptr_t g_frame_top = 0;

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
  g_frame_top = reinterpret_cast<uintptr_t>(__builtin_frame_address(0));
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
  return static_cast<size_t>(g_frame_top - p);
}

}  // namespace kestrel::fwsim
