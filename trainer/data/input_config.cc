#include "trainer/data/input_config.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace kestrel::data {

InputQuantization FitInputQuantization(const std::array<float, 3>& mean, const std::array<float, 3>& std_dev,
                                       int channels) {
  double low = std::numeric_limits<double>::infinity();
  double high = -low;
  for (int c = 0; c < channels; ++c) {
    if (!(std_dev[c] > 0)) throw std::invalid_argument("input config: std of channel " + std::to_string(c) + " <= 0");
    low = std::min(low, (0.0 - mean[c]) / std_dev[c]);
    high = std::max(high, (1.0 - mean[c]) / std_dev[c]);
  }
  InputQuantization quantization;
  const double scale = (high - low) / 255.0;
  quantization.scale = static_cast<float>(scale);
  quantization.zero_point = static_cast<int32_t>(std::lround(-128.0 - low / scale));
  return quantization;
}

int CropResizeShorterSide(const InputConfig& config) {
  return static_cast<int>(std::lround(256.0 / 224.0 * std::min(config.width, config.height)));
}

InputTransform MakeInputTransform(const InputConfig& config) {
  if (config.width < 1 || config.height < 1 || config.width > kMaxImageSide || config.height > kMaxImageSide) {
    throw std::invalid_argument("input config: size " + std::to_string(config.width) + "x" +
                                std::to_string(config.height) + " outside 1.." + std::to_string(kMaxImageSide));
  }
  if (!(config.quantization.scale > 0)) throw std::invalid_argument("input config: quantization scale <= 0");
  InputTransform transform;
  transform.width = config.width;
  transform.height = config.height;
  transform.order = config.order;
  transform.mode = config.resize == InputResize::kWholeView ? ResizeMode::kWholeView : ResizeMode::kCenterCrop;
  transform.resize_shorter_side = config.resize == InputResize::kCrop ? CropResizeShorterSide(config) : 0;
  transform.resample = config.resample;
  for (int c = 0; c < config.Channels(); ++c) {
    if (!(config.std_dev[c] > 0)) {
      throw std::invalid_argument("input config: std of channel " + std::to_string(c) + " <= 0");
    }
    if (!FoldPixelNormalisation(config.mean[c], config.std_dev[c], config.quantization.scale,
                                config.quantization.zero_point, &transform.pixel_multiplier_q16[c],
                                &transform.pixel_offset_q16[c])) {
      throw std::invalid_argument("input config: the pixel multiplier or offset of channel " + std::to_string(c) +
                                  " does not fit int32 (mean " + std::to_string(config.mean[c]) + ", std " +
                                  std::to_string(config.std_dev[c]) + ", input scale " +
                                  std::to_string(config.quantization.scale) + ")");
    }
  }
  return transform;
}

std::string ToString(InputResize resize) { return resize == InputResize::kWholeView ? "whole-view" : "crop"; }

InputResize ParseInputResize(const std::string& name) {
  if (name == "whole-view") return InputResize::kWholeView;
  if (name == "crop") return InputResize::kCrop;
  throw std::invalid_argument("unknown input mode '" + name + "' (whole-view, crop)");
}

std::string ToString(ResampleFilter resample) {
  switch (resample) {
    case ResampleFilter::kBilinear:
      return "bilinear";
    case ResampleFilter::kAreaWhenReducing:
      return "area";
  }
  throw std::invalid_argument("unknown resample filter " + std::to_string(static_cast<int>(resample)));
}

ResampleFilter ParseResampleFilter(const std::string& name) {
  if (name == "bilinear") return ResampleFilter::kBilinear;
  if (name == "area") return ResampleFilter::kAreaWhenReducing;
  throw std::invalid_argument("unknown input resample '" + name + "' (bilinear, area)");
}

}  // namespace kestrel::data
