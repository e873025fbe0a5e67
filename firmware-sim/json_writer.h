// A flat JSON object written field by field to a FILE (firmware-sim links nothing but the
// runtime, so no JSON library): strings are escaped as RFC 8259 requires, non-finite numbers
// become null.
#ifndef KESTREL_FIRMWARE_SIM_JSON_WRITER_H_
#define KESTREL_FIRMWARE_SIM_JSON_WRITER_H_

#include <cstdint>
#include <cstdio>

namespace kestrel::fwsim {

class JsonObjectWriter {
 public:
  explicit JsonObjectWriter(FILE* out);
  ~JsonObjectWriter();  // closes the object and ends the line

  void Number(const char* key, double value);
  void Integer(const char* key, int64_t value);
  void String(const char* key, const char* value);  // nullptr writes null
  void Bool(const char* key, bool value);
  void Null(const char* key);

 private:
  void Key(const char* key);
  void Quoted(const char* text);

  FILE* out_;
  bool first_ = true;
};

}  // namespace kestrel::fwsim

#endif  // KESTREL_FIRMWARE_SIM_JSON_WRITER_H_
