// Reference channel copy: one branch of a concat into its channel slice of the output.
#include <cstdint>
#include <cstring>

#include "kernels/reference/pixel.h"
#include "kestrel/kernels/reference.h"

namespace kestrel::kernels::reference {

void CopyChannels(const ConstInt8View& input, const Int8View& output) {
  // The planner places a branch that wrote straight into its slice at the same memory.
  if (input.data == output.data && input.pixel_stride == output.pixel_stride) return;
  for (int32_t y = 0; y < input.height; ++y) {
    for (int32_t x = 0; x < input.width; ++x) {
      std::memcpy(PixelAt(output, y, x), PixelAt(input, y, x), static_cast<size_t>(input.channels));
    }
  }
}

}  // namespace kestrel::kernels::reference
