// Text the operators' descriptions share. Internal to the runtime.
#ifndef KESTREL_SRC_OPS_OPERATOR_TEXT_H_
#define KESTREL_SRC_OPS_OPERATOR_TEXT_H_

#include <cstddef>
#include <cstdint>

namespace kestrel::ops {

// "" without padding, " pad 1" for the same pad on every side, " pad 0,1,0,1" (top, bottom, left,
// right) otherwise.
void PadText(int32_t top, int32_t bottom, int32_t left, int32_t right, char* text, size_t size);

}  // namespace kestrel::ops

#endif  // KESTREL_SRC_OPS_OPERATOR_TEXT_H_
