// An InputTransform for the preprocessing tests: the geometry given, and per channel the pixel
// fold q = (p * multiplier_q16 + offset_q16) / 65536.
#ifndef KESTREL_TESTS_RUNTIME_INPUT_TRANSFORM_FOR_TEST_H_
#define KESTREL_TESTS_RUNTIME_INPUT_TRANSFORM_FOR_TEST_H_

#include <cstdint>

#include "kestrel/preprocess.h"

namespace kestrel::test_support {

inline InputTransform TransformWithFold(int width, int height, ChannelOrder order, ResizeMode mode, int shorter,
                                        ResampleFilter resample, const int32_t (&multiplier_q16)[3],
                                        const int32_t (&offset_q16)[3]) {
  InputTransform t;
  t.width = width;
  t.height = height;
  t.order = order;
  t.mode = mode;
  t.resize_shorter_side = shorter;
  t.resample = resample;
  for (int c = 0; c < 3; ++c) t.pixel_multiplier_q16[c] = multiplier_q16[c], t.pixel_offset_q16[c] = offset_q16[c];
  return t;
}

}  // namespace kestrel::test_support

#endif  // KESTREL_TESTS_RUNTIME_INPUT_TRANSFORM_FOR_TEST_H_
