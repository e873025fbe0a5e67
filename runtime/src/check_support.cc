#include "check_support.h"

namespace kestrel::check {

PrintableName::PrintableName(const flatbuffers::String* name) {
  size_t n = 0;
  if (name != nullptr) {
    for (uint32_t i = 0; i < name->size() && n < kNameChars; ++i) {
      const char c = name->c_str()[i];
      text[n++] = (c >= 0x20 && c < 0x7f) ? c : '?';
    }
    if (name->size() > kNameChars) {
      for (int i = 0; i < 3; ++i) text[n++] = '.';
    }
  }
  text[n] = '\0';
}

Status ErrorWithPrefix(StatusCode code, const char* prefix, const char* format, va_list args) {
  char body[Status::kMessageCapacity];
  std::vsnprintf(body, sizeof body, format, args);
  return Status::Error(code, "%s%s", prefix, body);
}

Status Invalid(const char* format, ...) {
  va_list args;
  va_start(args, format);
  Status status = ErrorWithPrefix(StatusCode::kInvalidModel, "", format, args);
  va_end(args);
  return status;
}

ShapeText::ShapeText(const Dims& dims) {
  size_t n = 0;
  text[n++] = '[';
  for (int32_t i = 0; i < dims.rank; ++i) {
    n += static_cast<size_t>(
        std::snprintf(text + n, sizeof text - n, i == 0 ? "%lld" : ", %lld", static_cast<long long>(dims.d[i])));
  }
  std::snprintf(text + n, sizeof text - n, "]");
}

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
