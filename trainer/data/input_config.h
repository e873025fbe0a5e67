// What the network's input is: size, resize mode, normalisation and the int8 quantization of the
// normalised image. MakeInputTransform folds all of it into the runtime's integer preprocessing
// (kestrel/preprocess.h), the one function both training and the onboard runtime run, so the
// float network (which dequantizes with `quantization`) sees exactly the onboard input.
//
// Normalisation n = (p / 255 - mean[c]) / std[c] for an 8-bit pixel p; quantization
// q = round(n / scale) + zero_point, real value n = scale * (q - zero_point). Folded:
//   q = p * mul[c] / 2^16 + off[c] / 2^16,
//   mul[c] = 2^16 / (255 * std[c] * scale),  off[c] = 2^16 * (zero_point - mean[c] / (std[c] * scale)).
#ifndef KESTREL_TRAINER_DATA_INPUT_CONFIG_H_
#define KESTREL_TRAINER_DATA_INPUT_CONFIG_H_

#include <array>
#include <cstdint>
#include <string>

#include "kestrel/preprocess.h"

namespace kestrel::data {

// kWholeView: the whole frame resized to width x height, aspect ratio not kept (the paper's
// first change). kCrop: PoseNet's shorter side to round(256 / 224 * min(width, height)), then a
// width x height crop: random in training, centred in evaluation.
enum class InputResize { kWholeView, kCrop };

// real = scale * (q - zero_point), q int8.
struct InputQuantization {
  float scale = 1.0f;
  int32_t zero_point = 0;
};

// ImageNet statistics (torchvision), pixel values in [0, 1].
constexpr std::array<float, 3> kImageNetMean = {0.485f, 0.456f, 0.406f};
constexpr std::array<float, 3> kImageNetStd = {0.229f, 0.224f, 0.225f};

// The asymmetric int8 quantization that just holds the normalised range of every channel
// (the union over channels of [(0 - mean) / std, (1 - mean) / std]):
// scale = (max - min) / 255, zero_point = round(-128 - min / scale).
// ImageNet: range [-2.1179, 2.6400], scale 0.0186584, zero_point -14.
InputQuantization FitInputQuantization(const std::array<float, 3>& mean, const std::array<float, 3>& std_dev,
                                       int channels = 3);

struct InputConfig {
  int width = 224;
  int height = 224;
  InputResize resize = InputResize::kWholeView;
  std::array<float, 3> mean = kImageNetMean;
  std::array<float, 3> std_dev = kImageNetStd;
  InputQuantization quantization = FitInputQuantization(kImageNetMean, kImageNetStd);
  ChannelOrder order = ChannelOrder::kRgb;  // kGray: one channel, mean[0] / std_dev[0]
  // kAreaWhenReducing (new runs): box averaging on every axis the frame reduces by more than 2
  // (kestrel/preprocess.h). kBilinear: the rule of every run and model before the choice existed.
  ResampleFilter resample = ResampleFilter::kAreaWhenReducing;

  int Channels() const { return order == ChannelOrder::kGray ? 1 : 3; }
};

// round(256 / 224 * min(width, height)): 256 for a 224 x 224 input.
int CropResizeShorterSide(const InputConfig& config);

// The runtime's preprocessing parameters for `config`. Throws std::invalid_argument when the
// configuration cannot be represented (size < 1, std or scale <= 0, multiplier overflow).
InputTransform MakeInputTransform(const InputConfig& config);

// "whole-view", "crop"; ParseInputResize throws on other names.
std::string ToString(InputResize resize);
InputResize ParseInputResize(const std::string& name);

// "bilinear", "area"; ParseResampleFilter throws on other names.
std::string ToString(ResampleFilter resample);
ResampleFilter ParseResampleFilter(const std::string& name);

}  // namespace kestrel::data

#endif  // KESTREL_TRAINER_DATA_INPUT_CONFIG_H_
