// Normalisation and input quantization folded into the runtime's integer preprocessing.
#include "trainer/data/input_config.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

namespace kestrel::data {
namespace {

TEST(InputConfigTest, ImageNetQuantizationHoldsEveryChannel) {
  const InputQuantization q = FitInputQuantization(kImageNetMean, kImageNetStd);
  // Range [(0 - 0.485) / 0.229, (1 - 0.406) / 0.225] = [-2.11790, 2.64000]; 4.75790 / 255.
  EXPECT_NEAR(q.scale, 0.0186584, 1e-6);
  EXPECT_EQ(q.zero_point, -14);
  const InputConfig config;
  EXPECT_EQ(config.quantization.scale, q.scale) << "the default input uses it";
  EXPECT_EQ(config.quantization.zero_point, q.zero_point);
}

// Every 8-bit value of every channel, through the runtime's Preprocess, against
// round(((p / 255 - mean) / std) / scale) + zero_point computed in double.
TEST(InputConfigTest, FoldedTransformQuantizesTheNormalisedPixel) {
  InputConfig config;
  config.width = 1;
  config.height = 1;
  const InputTransform transform = MakeInputTransform(config);
  int mismatches = 0;
  for (int p = 0; p < 256; ++p) {
    const uint8_t pixel[3] = {uint8_t(p), uint8_t(p), uint8_t(p)};
    Frame frame;
    frame.pixels = pixel;
    frame.size_bytes = 3;
    frame.width = frame.height = 1;
    frame.stride_bytes = 3;
    frame.format = PixelFormat::kRgb888;
    int8_t out[3];
    ASSERT_TRUE(Preprocess(frame, transform, CropOffset(), out, sizeof(out)).ok());
    for (int c = 0; c < 3; ++c) {
      const double normalised = (p / 255.0 - config.mean[c]) / config.std_dev[c];
      const double exact = normalised / config.quantization.scale + config.quantization.zero_point;
      const double expected = std::clamp(std::round(exact), -128.0, 127.0);
      ASSERT_LE(std::abs(out[c] - expected), 1) << "p " << p << " channel " << c;
      mismatches += out[c] != expected;
      // The network dequantizes to within one step of the float normalisation.
      const double dequantized = config.quantization.scale * (out[c] - config.quantization.zero_point);
      ASSERT_LE(std::abs(dequantized - normalised), config.quantization.scale) << "p " << p << " channel " << c;
    }
    if (p == 0) {
      EXPECT_EQ(out[0], -128) << "red's low end is the range's low end";
    }
    if (p == 255) {
      EXPECT_EQ(out[2], 127) << "blue's high end is the range's high end";
    }
  }
  // Rounding of the Q16 constants moves a value only next to a .5 boundary.
  EXPECT_LE(mismatches, 8);
}

TEST(InputConfigTest, CropModeAndNames) {
  InputConfig config;
  config.resize = InputResize::kCrop;
  EXPECT_EQ(CropResizeShorterSide(config), 256);
  const InputTransform transform = MakeInputTransform(config);
  EXPECT_EQ(transform.mode, ResizeMode::kCenterCrop);
  EXPECT_EQ(transform.resize_shorter_side, 256);
  config.width = 112;
  config.height = 84;
  EXPECT_EQ(CropResizeShorterSide(config), 96);
  EXPECT_EQ(MakeInputTransform(InputConfig()).mode, ResizeMode::kWholeView);
  EXPECT_EQ(ParseInputResize(ToString(InputResize::kCrop)), InputResize::kCrop);
  EXPECT_EQ(ParseInputResize("whole-view"), InputResize::kWholeView);
  EXPECT_THROW(ParseInputResize("stretch"), std::invalid_argument);
}

TEST(InputConfigTest, ResampleRuleAndNames) {
  InputConfig config;
  EXPECT_EQ(config.resample, ResampleFilter::kAreaWhenReducing);  // new configurations
  EXPECT_EQ(MakeInputTransform(config).resample, ResampleFilter::kAreaWhenReducing);
  config.resample = ResampleFilter::kBilinear;
  EXPECT_EQ(MakeInputTransform(config).resample, ResampleFilter::kBilinear);
  EXPECT_EQ(ToString(ResampleFilter::kAreaWhenReducing), "area");
  EXPECT_EQ(ParseResampleFilter("area"), ResampleFilter::kAreaWhenReducing);
  EXPECT_EQ(ParseResampleFilter(ToString(ResampleFilter::kBilinear)), ResampleFilter::kBilinear);
  EXPECT_THROW(ParseResampleFilter("lanczos"), std::invalid_argument);
}

TEST(InputConfigTest, GrayUsesOneChannel) {
  InputConfig config;
  config.order = ChannelOrder::kGray;
  config.mean = {0.25f, 0, 0};
  config.std_dev = {0.25f, 0, 0};
  config.quantization = FitInputQuantization(config.mean, config.std_dev, 1);
  EXPECT_NEAR(config.quantization.scale, 4.0 / 255, 1e-7);  // [-1, 3]
  EXPECT_EQ(config.quantization.zero_point, -64);           // round(-128 + 1 / scale)
  const InputTransform transform = MakeInputTransform(config);
  EXPECT_EQ(OutputChannels(transform), 1);
  EXPECT_EQ(transform.pixel_multiplier_q16[1], 0);
}

TEST(InputConfigTest, RejectsUnusableConfigurations) {
  InputConfig config;
  config.width = 0;
  EXPECT_THROW(MakeInputTransform(config), std::invalid_argument);
  config = InputConfig();
  config.std_dev[1] = 0;
  EXPECT_THROW(MakeInputTransform(config), std::invalid_argument);
  config = InputConfig();
  config.quantization.scale = 0;
  EXPECT_THROW(MakeInputTransform(config), std::invalid_argument);
  config = InputConfig();
  config.quantization.scale = 1e-9f;  // multiplier beyond int32
  EXPECT_THROW(MakeInputTransform(config), std::invalid_argument);
}

}  // namespace
}  // namespace kestrel::data
