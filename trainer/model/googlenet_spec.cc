#include "trainer/model/googlenet_spec.h"

#include <algorithm>
#include <cmath>

namespace kestrel::model {

int ScaledChannels(int channels, double width_multiplier) {
  const int scaled = static_cast<int>(std::lround(channels * width_multiplier / 4.0)) * 4;
  return std::max(4, scaled);
}

std::vector<StageSpec> GoogLeNetStages(double width_multiplier) {
  auto c = [width_multiplier](int channels) { return ScaledChannels(channels, width_multiplier); };
  std::vector<StageSpec> stages;
  auto conv = [&](const char* name, int in, int out, int kernel, int stride, int padding) {
    StageSpec s{StageSpecKind::kConv, {name, in, out, kernel, stride, padding}, {}, {}};
    stages.push_back(s);
  };
  auto pool = [&](const char* name, int kernel, int stride) {
    StageSpec s{StageSpecKind::kMaxPool, {}, {name, kernel, stride, 0, true}, {}};
    stages.push_back(s);
  };
  int in = 0;  // channels entering the next inception block
  auto inception = [&](const char* name, int b1, int b2r, int b2, int b3r, int b3, int b4) {
    StageSpec s{StageSpecKind::kInception, {}, {}, {name, in, c(b1), c(b2r), c(b2), c(b3r), c(b3), c(b4)}};
    in = s.inception.out_channels();
    stages.push_back(s);
  };

  conv("conv1", 3, c(64), 7, 2, 3);
  pool("maxpool1", 3, 2);
  conv("conv2", c(64), c(64), 1, 1, 0);
  conv("conv3", c(64), c(192), 3, 1, 1);
  pool("maxpool2", 3, 2);
  in = c(192);
  inception("inception3a", 64, 96, 128, 16, 32, 32);
  inception("inception3b", 128, 128, 192, 32, 96, 64);
  pool("maxpool3", 3, 2);
  inception("inception4a", 192, 96, 208, 16, 48, 64);
  inception("inception4b", 160, 112, 224, 24, 64, 64);
  inception("inception4c", 128, 128, 256, 24, 64, 64);
  inception("inception4d", 112, 144, 288, 32, 64, 64);
  inception("inception4e", 256, 160, 320, 32, 128, 128);
  pool("maxpool4", 2, 2);
  inception("inception5a", 256, 160, 320, 32, 128, 128);
  inception("inception5b", 384, 192, 384, 48, 128, 128);
  return stages;
}

int GoogLeNetFeatureChannels(double width_multiplier) {
  return GoogLeNetStages(width_multiplier).back().inception.out_channels();
}

}  // namespace kestrel::model
