// Model files on the host: 64-byte aligned memory to load them into (the runtime needs 16),
// crash-safe writing (temporary file in the same directory, fsync, rename), and the bytes as a
// C source file for firmware that has no file system.
#ifndef KESTREL_TRAINER_MODEL_FILE_MODEL_FILE_H_
#define KESTREL_TRAINER_MODEL_FILE_MODEL_FILE_H_

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

namespace kestrel::model_file {

// A byte buffer whose data is 64-byte aligned.
class AlignedBytes {
 public:
  static constexpr size_t kAlignment = 64;
  AlignedBytes() = default;
  explicit AlignedBytes(size_t size);
  explicit AlignedBytes(const std::vector<uint8_t>& bytes);

  uint8_t* data() { return data_.get(); }
  const uint8_t* data() const { return data_.get(); }
  size_t size() const { return size_; }

 private:
  struct Free {
    void operator()(uint8_t* p) const { std::free(p); }
  };
  std::unique_ptr<uint8_t, Free> data_;
  size_t size_ = 0;
};

// FlatBuffers address at most 2 GiB, so no model or golden file is larger.
inline constexpr uint64_t kMaxReadFileBytes = uint64_t{1} << 31;

// Reads a whole file; throws std::runtime_error naming the path and the reason (a folder, a
// file larger than kMaxReadFileBytes).
AlignedBytes ReadFileAligned(const std::string& path);

// Writes `bytes` to `path` so that a crash leaves either the old file or the new one
// (trainer/util/atomic_file.h). Throws std::runtime_error.
void WriteFileAtomically(const std::string& path, const std::vector<uint8_t>& bytes);

// The model bytes as a C99 source file (docs/integrating.md, embedding the model bytes):
//   const unsigned char SYMBOL[N] (64-byte aligned, so the runtime reads it in place: it needs 16,
//   and the file's buffers sit at multiples of 64) and const size_t SYMBOL_size = N;
// const, so a linker puts both in flash / .rodata. The alignment is GCC's and Clang's attribute
// (arm-none-eabi-gcc included), _Alignas under another C11 compiler. Throws
// std::invalid_argument for a symbol that is not a C identifier, or no bytes.
std::string ModelAsCSource(const uint8_t* bytes, size_t size, const std::string& symbol);

// ModelAsCSource written atomically to `path`. Throws std::runtime_error naming the path.
void WriteModelCSource(const std::string& path, const uint8_t* bytes, size_t size, const std::string& symbol);

}  // namespace kestrel::model_file

#endif  // KESTREL_TRAINER_MODEL_FILE_MODEL_FILE_H_
