// Test-side definitions of the runtime's arithmetic, written from docs/integer-arithmetic.md
// and NOT from the runtime's code (no runtime helper is called here), plus random data and
// strided tensors with guard bytes for the kernel tests.
#ifndef KESTREL_TESTS_RUNTIME_KERNEL_TEST_SUPPORT_H_
#define KESTREL_TESTS_RUNTIME_KERNEL_TEST_SUPPORT_H_

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "kestrel/kernels/kernel_types.h"

namespace kestrel::testing {

// floor(a / b) for b > 0.
inline int64_t FloorDivide(int64_t a, int64_t b) {
  int64_t q = a / b;
  if (a % b != 0 && a < 0) --q;
  return q;
}

inline int64_t Clamp(int64_t x, int64_t lo, int64_t hi) { return x < lo ? lo : (x > hi ? hi : x); }

// round(x / 2^exponent) with ties away from zero (exponent 0..62, |x| < 2^62).
inline int64_t RoundHalfAwayDivideByPowerOfTwo(int64_t x, int exponent) {
  if (exponent == 0) return x;
  const int64_t magnitude = x < 0 ? -x : x;
  const int64_t rounded = (2 * magnitude + (int64_t{1} << exponent)) >> (exponent + 1);
  return x < 0 ? -rounded : rounded;
}

// The requantization's definition: x = saturate(acc * 2^left); high = round(x * M / 2^31) with
// ties toward +infinity (x = M = INT32_MIN gives INT32_MAX); result = round(high / 2^right)
// with ties away from zero.
inline int32_t DefinedMultiplyByQuantizedMultiplier(int64_t acc, int32_t multiplier, int32_t shift) {
  const int left = shift > 0 ? shift : 0;
  const int right = shift > 0 ? 0 : -shift;
  const int64_t x = Clamp(acc * (int64_t{1} << left), INT32_MIN, INT32_MAX);
  int64_t high = FloorDivide(x * multiplier + (int64_t{1} << 30), int64_t{1} << 31);
  if (x == INT32_MIN && multiplier == INT32_MIN) high = INT32_MAX;
  return static_cast<int32_t>(RoundHalfAwayDivideByPowerOfTwo(high, right));
}

// Per-channel (or per-tensor) requantization parameters as the test owns them.
struct RequantData {
  std::vector<int32_t> multiplier;
  std::vector<int32_t> shift;
  int32_t output_zero_point = 0;
  int32_t output_min = -128;
  int32_t output_max = 127;

  kernels::Requantization View() const {
    kernels::Requantization r;
    r.multiplier = multiplier.data();
    r.shift = shift.data();
    r.count = static_cast<int32_t>(multiplier.size());
    r.output_zero_point = output_zero_point;
    r.output_min = output_min;
    r.output_max = output_max;
    return r;
  }

  int32_t Apply(int64_t acc, size_t channel) const {
    EXPECT_TRUE(acc >= INT32_MIN && acc <= INT32_MAX) << "the test case breaks the accumulator bound: " << acc;
    const size_t i = multiplier.size() == 1 ? 0 : channel;
    const int64_t value =
        int64_t{DefinedMultiplyByQuantizedMultiplier(acc, multiplier[i], shift[i])} + output_zero_point;
    return static_cast<int32_t>(Clamp(value, output_min, output_max));
  }
};

// (multiplier, shift) of a real multiplier m > 0: m = f * 2^e with f in [0.5, 1) (frexp),
// multiplier = round(f * 2^31) (2^31 moves to 2^30 with e + 1), shift = e.
struct QuantizedMultiplier {
  int32_t multiplier;
  int32_t shift;
};
inline QuantizedMultiplier QuantizeMultiplier(double real) {
  int exponent = 0;
  const double fraction = std::frexp(real, &exponent);
  int64_t m = std::llround(std::ldexp(fraction, 31));
  if (m == (int64_t{1} << 31)) {
    m /= 2;
    ++exponent;
  }
  return QuantizedMultiplier{static_cast<int32_t>(m), exponent};
}
inline double RealMultiplier(int32_t multiplier, int32_t shift) { return std::ldexp(double(multiplier), shift - 31); }

class Random {
 public:
  explicit Random(uint32_t seed) : engine_(seed) {}
  int32_t Int(int32_t lo, int32_t hi) { return std::uniform_int_distribution<int32_t>(lo, hi)(engine_); }
  int64_t Int64(int64_t lo, int64_t hi) { return std::uniform_int_distribution<int64_t>(lo, hi)(engine_); }
  double Real(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(engine_); }
  bool Chance(double p) { return Real(0, 1) < p; }
  std::vector<int8_t> Int8s(size_t n, int32_t lo = INT8_MIN, int32_t hi = INT8_MAX) {
    std::vector<int8_t> v(n);
    for (int8_t& x : v) x = static_cast<int8_t>(Int(lo, hi));
    return v;
  }
  std::vector<int32_t> Int32s(size_t n, int32_t lo, int32_t hi) {
    std::vector<int32_t> v(n);
    for (int32_t& x : v) x = Int(lo, hi);
    return v;
  }

 private:
  std::mt19937 engine_;
};

// An NHWC int8 tensor stored as channels [channel_offset, channel_offset + channels) of pixels
// `pixel_stride` apart (a concat slice when pixel_stride > channels), followed by guard bytes.
// Every byte outside the view starts random, so a kernel that writes outside it is caught.
class StridedTensor {
 public:
  static constexpr size_t kGuardBytes = 64;

  StridedTensor(int32_t height, int32_t width, int32_t channels, int32_t pixel_stride, int32_t channel_offset,
                Random& random)
      : height_(height),
        width_(width),
        channels_(channels),
        pixel_stride_(pixel_stride),
        channel_offset_(channel_offset),
        storage_(random.Int8s(size_t(height) * size_t(width) * size_t(pixel_stride) + kGuardBytes)) {}

  int8_t& at(int32_t y, int32_t x, int32_t c) {
    return storage_[(size_t(y) * size_t(width_) + size_t(x)) * size_t(pixel_stride_) + size_t(channel_offset_) +
                    size_t(c)];
  }
  int8_t at(int32_t y, int32_t x, int32_t c) const { return const_cast<StridedTensor*>(this)->at(y, x, c); }

  kernels::Int8View View() {
    return kernels::Int8View{storage_.data() + channel_offset_, height_, width_, channels_, pixel_stride_};
  }
  kernels::ConstInt8View ConstView() const {
    return kernels::ConstInt8View{storage_.data() + channel_offset_, height_, width_, channels_, pixel_stride_};
  }
  // True when storage byte `index` is an element of the view.
  bool InView(size_t index) const {
    if (index >= size_t(height_) * size_t(width_) * size_t(pixel_stride_)) return false;
    const size_t c = index % size_t(pixel_stride_);
    return c >= size_t(channel_offset_) && c < size_t(channel_offset_ + channels_);
  }
  const std::vector<int8_t>& storage() const { return storage_; }
  int32_t height() const { return height_; }
  int32_t width() const { return width_; }
  int32_t channels() const { return channels_; }

 private:
  int32_t height_, width_, channels_, pixel_stride_, channel_offset_;
  std::vector<int8_t> storage_;
};

// A tensor of the given size that is dense or, with probability 1/2, a slice of a wider one.
inline StridedTensor RandomLayoutTensor(int32_t height, int32_t width, int32_t channels, Random& random) {
  if (random.Chance(0.5)) return StridedTensor(height, width, channels, channels, 0, random);
  const int32_t before = random.Int(0, 9);
  const int32_t after = random.Int(0, 9);
  return StridedTensor(height, width, channels, before + channels + after, before, random);
}

// The number of bytes outside the view that differ from `before` (the storage before a kernel ran).
inline size_t BytesChangedOutsideView(const StridedTensor& tensor, const std::vector<int8_t>& before) {
  size_t changed = 0;
  for (size_t i = 0; i < before.size(); ++i) {
    if (!tensor.InView(i) && tensor.storage()[i] != before[i]) ++changed;
  }
  return changed;
}

}  // namespace kestrel::testing

#endif  // KESTREL_TESTS_RUNTIME_KERNEL_TEST_SUPPORT_H_
