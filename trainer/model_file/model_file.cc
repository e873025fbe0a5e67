#include "trainer/model_file/model_file.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "trainer/util/atomic_file.h"

namespace kestrel::model_file {
namespace {

[[noreturn]] void Fail(const std::string& what, const std::string& path) {
  throw std::runtime_error(what + " '" + path + "': " + std::strerror(errno));
}

}  // namespace

AlignedBytes::AlignedBytes(size_t size) : size_(size) {
  const size_t rounded = (size + kAlignment - 1) / kAlignment * kAlignment;
  data_.reset(static_cast<uint8_t*>(std::aligned_alloc(kAlignment, rounded == 0 ? kAlignment : rounded)));
  if (!data_) throw std::bad_alloc();
}

AlignedBytes::AlignedBytes(const std::vector<uint8_t>& bytes) : AlignedBytes(bytes.size()) {
  if (!bytes.empty()) std::memcpy(data_.get(), bytes.data(), bytes.size());
}

AlignedBytes ReadFileAligned(const std::string& path) {
  // fopen opens a folder too, whose "size" then asks for 2^63 bytes.
  std::error_code error;
  if (std::filesystem::is_directory(path, error)) {
    throw std::runtime_error("cannot read '" + path + "': it is a folder, not a file");
  }
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) Fail("cannot open", path);
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> closer(file, &std::fclose);
  if (std::fseek(file, 0, SEEK_END) != 0) Fail("cannot seek in", path);
  const long size = std::ftell(file);
  if (size < 0 || std::fseek(file, 0, SEEK_SET) != 0) Fail("cannot size", path);
  if (static_cast<uint64_t>(size) > kMaxReadFileBytes) {
    throw std::runtime_error("cannot read '" + path + "': " + std::to_string(size) +
                             " bytes, more than a model or golden file can be (" + std::to_string(kMaxReadFileBytes) +
                             " bytes: FlatBuffers' 32-bit offsets)");
  }
  AlignedBytes bytes(static_cast<size_t>(size));
  if (std::fread(bytes.data(), 1, bytes.size(), file) != bytes.size()) Fail("cannot read", path);
  return bytes;
}

void WriteFileAtomically(const std::string& path, const std::vector<uint8_t>& bytes) {
  util::WriteFileAtomically(path, bytes.data(), bytes.size());
}

std::string ModelAsCSource(const uint8_t* bytes, size_t size, const std::string& symbol) {
  const bool identifier = !symbol.empty() && !std::isdigit(static_cast<unsigned char>(symbol[0])) &&
                          std::all_of(symbol.begin(), symbol.end(),
                                      [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; });
  if (!identifier) throw std::invalid_argument("C array name '" + symbol + "' is not a C identifier");
  if (size == 0) throw std::invalid_argument("no model bytes to write as a C array");
  const std::string n = std::to_string(size);
  std::string out;
  out.reserve(size * 5 + 1024);
  out += "/* A Kestrel model, " + n +
         " bytes, written by kestrel (docs/integrating.md). Declare it with\n"
         " *   extern const unsigned char " +
         symbol +
         "[];\n"
         " *   extern const size_t " +
         symbol +
         "_size;\n"
         " * and pass both to kestrel_model_load (C) or kestrel::Model::Load (C++). */\n"
         "#include <stddef.h>\n\n"
         "#if defined(__GNUC__) || defined(__clang__)\n"
         "__attribute__((aligned(64)))\n"
         "#elif defined(__STDC_VERSION__) && __STDC_VERSION__ >= 201112L\n"
         "_Alignas(64)\n"
         "#else\n"
         "#error \"no way known to align the model array: it must be 16-byte aligned\"\n"
         "#endif\n"
         "const unsigned char " +
         symbol + "[" + n + "] = {";
  char hex[16];
  for (size_t i = 0; i < size; ++i) {
    std::snprintf(hex, sizeof hex, "%s0x%02x,", i % 16 == 0 ? "\n  " : " ", bytes[i]);
    out += hex;
  }
  out += "\n};\nconst size_t " + symbol + "_size = " + n + ";\n";
  return out;
}

void WriteModelCSource(const std::string& path, const uint8_t* bytes, size_t size, const std::string& symbol) {
  const std::string text = ModelAsCSource(bytes, size, symbol);
  util::WriteFileAtomically(path, text);
}

}  // namespace kestrel::model_file
