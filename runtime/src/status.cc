#include "kestrel/status.h"

#include <cstdarg>
#include <cstdio>

namespace kestrel {

const char* StatusCodeName(StatusCode code) {
  switch (code) {
    case StatusCode::kOk:
      return "ok";
    case StatusCode::kInvalidArgument:
      return "invalid argument";
    case StatusCode::kInvalidModel:
      return "invalid model";
    case StatusCode::kCorruptWeights:
      return "corrupt weights";
    case StatusCode::kUnsupported:
      return "unsupported";
    case StatusCode::kArenaTooSmall:
      return "arena too small";
    case StatusCode::kInternal:
      return "internal error";
    case StatusCode::kCorruptModel:
      return "corrupt model";
  }
  return "unknown status";
}

Status Status::Error(StatusCode code, const char* format, ...) {
  Status status;
  status.code_ = code;
  va_list args;
  va_start(args, format);
  std::vsnprintf(status.message_, kMessageCapacity, format, args);
  va_end(args);
  return status;
}

}  // namespace kestrel
