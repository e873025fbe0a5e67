#include "firmware-sim/json_writer.h"

#include <cinttypes>
#include <cmath>

namespace kestrel::fwsim {

JsonObjectWriter::JsonObjectWriter(FILE* out) : out_(out) { std::fputc('{', out_); }

JsonObjectWriter::~JsonObjectWriter() { std::fputs("}\n", out_); }

void JsonObjectWriter::Key(const char* key) {
  if (!first_) std::fputs(", ", out_);
  first_ = false;
  Quoted(key);
  std::fputs(": ", out_);
}

void JsonObjectWriter::Quoted(const char* text) {
  std::fputc('"', out_);
  for (const char* p = text; *p != '\0'; ++p) {
    const unsigned char c = static_cast<unsigned char>(*p);
    if (c == '"' || c == '\\') {
      std::fputc('\\', out_);
      std::fputc(c, out_);
    } else if (c < 0x20) {
      std::fprintf(out_, "\\u%04x", c);
    } else {
      std::fputc(c, out_);
    }
  }
  std::fputc('"', out_);
}

void JsonObjectWriter::Number(const char* key, double value) {
  Key(key);
  if (std::isfinite(value)) {
    std::fprintf(out_, "%.12g", value);
  } else {
    std::fputs("null", out_);
  }
}

void JsonObjectWriter::Integer(const char* key, int64_t value) {
  Key(key);
  std::fprintf(out_, "%" PRId64, value);
}

void JsonObjectWriter::String(const char* key, const char* value) {
  Key(key);
  if (value == nullptr) {
    std::fputs("null", out_);
  } else {
    Quoted(value);
  }
}

void JsonObjectWriter::Bool(const char* key, bool value) {
  Key(key);
  std::fputs(value ? "true" : "false", out_);
}

void JsonObjectWriter::Null(const char* key) {
  Key(key);
  std::fputs("null", out_);
}

}  // namespace kestrel::fwsim
