// Stack high-water marks by painting: Paint() fills kPaintBytes of stack below the caller's
// frame with a pattern; the call that follows in the same function uses the stack from that
// frame down; Used() then finds the deepest byte that no longer holds the pattern. What it
// measures is the stack of whatever ran between the two (runtime calls, in the simulator),
// counted from the top of the painted area, which lies just below the caller's stack pointer:
// exact to within the painting function's few saved bytes (16 to 32).
//
//   StackMeter::Paint();
//   session.Push(frame, &pose);
//   size_t bytes = StackMeter::Used();
//
// POSIX-only and portable (no inline assembly beyond a compiler barrier): the painted array
// is an ordinary local, so the operating system maps the pages as the stack grows. Under
// AddressSanitizer frames move to a fake stack and carry redzones, so nothing is measured.
#ifndef KESTREL_FIRMWARE_SIM_STACK_METER_H_
#define KESTREL_FIRMWARE_SIM_STACK_METER_H_

#include <cstddef>

namespace kestrel::fwsim {

class StackMeter {
 public:
  static constexpr size_t kPaintBytes = size_t{256} << 10;
  static constexpr unsigned char kPattern = 0xA5;

  // Whether this build can measure (false under AddressSanitizer).
  static bool Available();
  static void Paint();
  // Bytes used below the painting caller's frame since Paint(); kPaintBytes or more means the
  // painted area was exhausted (the true figure is larger).
  static size_t Used();
};

}  // namespace kestrel::fwsim

#endif  // KESTREL_FIRMWARE_SIM_STACK_METER_H_
