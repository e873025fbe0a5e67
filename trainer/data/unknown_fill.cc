#include "trainer/data/unknown_fill.h"

#include <stdexcept>

namespace kestrel::data {

std::string ToString(UnknownFill fill) {
  switch (fill) {
    case UnknownFill::kBlack:
      return "black";
    case UnknownFill::kBorder:
      return "border";
    case UnknownFill::kMean:
      return "mean";
  }
  return "?";
}

UnknownFill ParseUnknownFill(const std::string& name) {
  for (const UnknownFill fill : {UnknownFill::kBlack, UnknownFill::kBorder, UnknownFill::kMean}) {
    if (name == ToString(fill)) return fill;
  }
  throw std::invalid_argument("unknown fill '" + name + "' (black, border or mean)");
}

}  // namespace kestrel::data
