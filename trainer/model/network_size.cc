#include "trainer/model/network_size.h"

#include <cmath>
#include <cstdio>

namespace kestrel::model {
namespace {

struct Shape {
  double channels, height, width;
  double Elements() const { return channels * height * width; }
};

// Output side of a conv or (ceil_mode) max pool, as libtorch computes it; < 1: no output.
double OutputSide(double in, int kernel, int stride, int padding, bool ceil_mode) {
  const double span = in + 2.0 * padding - kernel;
  if (span < 0) return 0;
  double out = (ceil_mode ? std::ceil(span / stride) : std::floor(span / stride)) + 1;
  if (ceil_mode && (out - 1) * stride >= in + padding) out -= 1;  // the last window starts inside
  return out;
}

void Weight(const std::string& name, double elements, double biases, NetworkSize* size) {
  size->parameters += elements + biases;
  if (elements > size->largest_weight) {
    size->largest_weight = elements;
    size->largest_weight_name = name;
  }
}

void Activation(const std::string& name, const Shape& shape, double kept_copies, NetworkSize* size) {
  const double elements = shape.Elements();
  size->training_values += kept_copies * elements;
  if (elements > size->largest_activation) {
    size->largest_activation = elements;
    size->largest_activation_name = name;
  }
}

// A conv-BN-ReLU: weights (no bias: BN follows), BN scale and shift; its conv, BN and ReLU
// outputs are kept.
Shape Conv(const std::string& name, const Shape& in, double out_channels, int kernel, int stride, int padding,
           NetworkSize* size) {
  Weight(name, in.channels * out_channels * kernel * kernel, 2 * out_channels, size);
  const Shape out{out_channels, OutputSide(in.height, kernel, stride, padding, false),
                  OutputSide(in.width, kernel, stride, padding, false)};
  Activation(name, out, 3, size);
  return out;
}

// A max pool keeps its output and its indices (int64: two floats' worth).
Shape Pool(const std::string& name, const Shape& in, int kernel, int stride, int padding, NetworkSize* size) {
  const Shape out{in.channels, OutputSide(in.height, kernel, stride, padding, true),
                  OutputSide(in.width, kernel, stride, padding, true)};
  Activation(name, out, 3, size);
  return out;
}

void Problem(const std::string& name, const Shape& shape, NetworkSize* size) {
  if (!size->problem.empty() || (shape.height >= 1 && shape.width >= 1)) return;
  size->problem = name + ": no output at this input size (the input is too small)";
}

}  // namespace

NetworkSize EstimateBackbone(const std::vector<StageSpec>& stages, int channels, int height, int width) {
  NetworkSize size;
  Shape x{double(channels), double(height), double(width)};
  Activation("input", x, 1, &size);
  for (size_t i = 0; i < stages.size(); ++i) {
    const StageSpec& s = stages[i];
    switch (s.kind) {
      case StageSpecKind::kConv:
        x = Conv(s.conv.name, x, s.conv.out_channels, s.conv.kernel, s.conv.stride, s.conv.padding, &size);
        Problem(s.conv.name, x, &size);
        break;
      case StageSpecKind::kMaxPool:
        x = Pool(s.pool.name, x, s.pool.kernel, s.pool.stride, s.pool.padding, &size);
        Problem(s.pool.name, x, &size);
        break;
      case StageSpecKind::kInception: {
        const InceptionSpec& n = s.inception;
        Conv(n.name + ".branch1", x, n.ch1x1, 1, 1, 0, &size);
        Conv(n.name + ".branch2", Conv(n.name + ".branch2.reduce", x, n.ch3x3_reduce, 1, 1, 0, &size), n.ch3x3, 3, 1, 1,
             &size);
        Conv(n.name + ".branch3", Conv(n.name + ".branch3.reduce", x, n.ch5x5_reduce, 1, 1, 0, &size), n.ch5x5, 3, 1, 1,
             &size);
        Conv(n.name + ".branch4", Pool(n.name + ".branch4.pool", x, 3, 1, 1, &size), n.pool_proj, 1, 1, 0, &size);
        x = Shape{double(n.out_channels()), x.height, x.width};
        Activation(n.name, x, 1, &size);  // the concatenation
        break;
      }
    }
  }
  return size;
}

void AddFcHead(double features, double fc_features, NetworkSize* size) {
  Weight("fc", features * fc_features, fc_features, size);
  Weight("fc_position + fc_orientation", fc_features * 7, 7, size);
  size->training_values += 3 * fc_features;  // FC, ReLU and dropout outputs
}

void AddLstmHead(double features, double hidden, NetworkSize* size) {
  for (const char* cell : {"position_cell", "orientation_cell"}) {
    Weight(cell, 4 * hidden * (features + hidden), 8 * hidden, size);
    size->training_values += 6 * hidden;  // gates, cell and hidden state per step
  }
  Weight("fc_position + fc_orientation", hidden * 7, 7, size);
}

std::string ByteText(double bytes) {
  const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"};
  int unit = 0;
  while (bytes >= 1024 && unit < 6) {
    bytes /= 1024;
    ++unit;
  }
  char text[64];
  std::snprintf(text, sizeof(text), unit == 0 ? "%.0f %s" : "%.1f %s", bytes, units[unit]);
  return text;
}

std::string CountText(double count) {
  char text[32];
  std::snprintf(text, sizeof(text), count < 1e7 ? "%.10g" : "%.3g", count);
  return text;
}

}  // namespace kestrel::model
