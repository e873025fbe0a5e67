// Status: the runtime's only error channel (no exceptions, no heap).
//
// A Status is a code plus a fixed-size message that says what was wrong and where (operator,
// tensor, field). It is returned by value; formatting uses snprintf into the inline buffer.
#ifndef KESTREL_STATUS_H_
#define KESTREL_STATUS_H_

#include <cstdint>

namespace kestrel {

enum class StatusCode : uint8_t {
  kOk = 0,
  kInvalidArgument,  // a caller passed something unusable (null pointer, bad size, bad frame)
  kInvalidModel,     // the model bytes failed verification
  kCorruptWeights,   // the weights' CRC does not match
  kUnsupported,      // a valid model asks for something this build cannot do
  kArenaTooSmall,    // the caller's arena cannot hold the plan
  kInternal,         // a broken invariant inside the runtime
  kCorruptModel,     // the file's CRC does not match, and the weights' does: a byte outside them changed
};

const char* StatusCodeName(StatusCode code);

class Status {
 public:
  static constexpr int kMessageCapacity = 200;

  Status() = default;  // ok
  static Status Ok() { return Status(); }
  // printf-style message; truncated to kMessageCapacity - 1 characters.
  static Status Error(StatusCode code, const char* format, ...) __attribute__((format(printf, 2, 3)));

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const char* message() const { return message_; }

 private:
  StatusCode code_ = StatusCode::kOk;
  char message_[kMessageCapacity] = {};
};

}  // namespace kestrel

#define KESTREL_RETURN_IF_ERROR(expr)                  \
  do {                                                 \
    ::kestrel::Status kestrel_status_ = (expr);        \
    if (!kestrel_status_.ok()) return kestrel_status_; \
  } while (0)

#endif  // KESTREL_STATUS_H_
