#include <cinttypes>
#include <cstdio>

#include "ops/operator.h"
#include "ops/operator_text.h"

namespace kestrel::ops {

const OperatorDef* OperatorDefOf(fb::OperatorOptions type) {
  switch (type) {
    case fb::OperatorOptions::Conv2DOptions:
      return &kConv2D;
    case fb::OperatorOptions::Pool2DOptions:
      return &kPool2D;
    case fb::OperatorOptions::ConcatOptions:
      return &kConcat;
    case fb::OperatorOptions::FullyConnectedOptions:
      return &kFullyConnected;
    case fb::OperatorOptions::LstmCellOptions:
      return &kLstmCell;
    case fb::OperatorOptions::PoseOutputOptions:
      return &kPoseOutput;
    case fb::OperatorOptions::NONE:
      return nullptr;
  }
  return nullptr;
}

void PadText(int32_t top, int32_t bottom, int32_t left, int32_t right, char* text, size_t size) {
  if (top == bottom && left == right && top == left) {
    if (top == 0) {
      std::snprintf(text, size, "%s", "");
    } else {
      std::snprintf(text, size, " pad %" PRId32, top);
    }
    return;
  }
  std::snprintf(text, size, " pad %" PRId32 ",%" PRId32 ",%" PRId32 ",%" PRId32, top, bottom, left, right);
}

}  // namespace kestrel::ops
