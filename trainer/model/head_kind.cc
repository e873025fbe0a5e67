#include "trainer/model/head_kind.h"

#include <stdexcept>

namespace kestrel::model {

std::string ToString(HeadKind head) { return head == HeadKind::kFc ? "fc" : "lstm"; }

HeadKind ParseHeadKind(const std::string& name) {
  if (name == "fc") return HeadKind::kFc;
  if (name == "lstm") return HeadKind::kLstm;
  throw std::invalid_argument("unknown head '" + name + "' (fc, lstm)");
}

}  // namespace kestrel::model
