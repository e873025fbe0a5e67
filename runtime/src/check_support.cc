#include "check_support.h"

namespace kestrel::check {

const char* TypeName(fb::ElementType type) {
  switch (type) {
    case fb::ElementType::INT8:
      return "int8";
    case fb::ElementType::INT16:
      return "int16";
    case fb::ElementType::INT32:
      return "int32";
  }
  return "unknown type";
}

const OperatorVector* OperatorList(const fb::Model& model, Stage stage) {
  switch (stage) {
    case Stage::kBackbone:
      return model.backbone();
    case Stage::kRecurrent:
      return model.head_recurrent();
    case Stage::kReadout:
      return model.head_readout();
  }
  return nullptr;
}

}  // namespace kestrel::check
