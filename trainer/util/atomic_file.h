// Crash-safe file writing: a file written this way is, after a crash or SIGKILL at any moment,
// either its old complete version or its new complete version, never a mixture or a prefix.
//
// The bytes go to a temporary file beside the target (NAME.tmp.PID), which is flushed to disk
// (fsync), renamed over the target (rename is atomic within a file system), and the directory
// is flushed so the rename itself survives a power cut. A process killed mid-write leaves its
// temporary behind; RemoveStaleTemporaries clears those of processes that no longer run.
#ifndef KESTREL_TRAINER_UTIL_ATOMIC_FILE_H_
#define KESTREL_TRAINER_UTIL_ATOMIC_FILE_H_

#include <cstddef>
#include <filesystem>
#include <string_view>

namespace kestrel::util {

// Throws std::runtime_error naming the file and the system's reason (a `path` that is a folder
// before anything is written); the temporary is removed on every failure.
void WriteFileAtomically(const std::filesystem::path& path, const void* data, size_t size);
inline void WriteFileAtomically(const std::filesystem::path& path, std::string_view text) {
  WriteFileAtomically(path, text.data(), text.size());
}

// Whether `name` is a temporary of WriteFileAtomically (NAME.tmp.PID).
bool IsAtomicTemporary(const std::filesystem::path& name);

// Deletes the temporaries in `dir` whose writing process no longer runs; returns how many.
int RemoveStaleTemporaries(const std::filesystem::path& dir);

}  // namespace kestrel::util

#endif  // KESTREL_TRAINER_UTIL_ATOMIC_FILE_H_
