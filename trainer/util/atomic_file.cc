#include "trainer/util/atomic_file.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <system_error>

namespace kestrel::util {
namespace {

namespace fs = std::filesystem;
constexpr std::string_view kTemporaryInfix = ".tmp.";

[[noreturn]] void Fail(const std::string& what, const fs::path& path, int error) {
  throw std::runtime_error(what + " '" + path.string() + "': " + std::strerror(error));
}

// The PID in NAME.tmp.PID, or 0 when `name` is not of that form.
long TemporaryPid(const std::string& name) {
  const size_t at = name.rfind(kTemporaryInfix);
  if (at == std::string::npos || at == 0) return 0;
  const std::string digits = name.substr(at + kTemporaryInfix.size());
  if (digits.empty() || digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos) return 0;
  return std::strtol(digits.c_str(), nullptr, 10);
}

void WriteAll(int fd, const void* data, size_t size, const fs::path& path) {
  const auto* bytes = static_cast<const unsigned char*>(data);
  size_t written = 0;
  while (written < size) {
    const ssize_t n = ::write(fd, bytes + written, size - written);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) Fail("cannot write", path, n < 0 ? errno : EIO);
    written += static_cast<size_t>(n);
  }
}

}  // namespace

void WriteFileAtomically(const fs::path& path, const void* data, size_t size) {
  // rename() cannot put a file where a folder is: say so before a byte is written.
  std::error_code error;
  if (fs::is_directory(path, error)) {
    throw std::runtime_error("cannot write '" + path.string() + "': it is a folder; give a file name");
  }
  fs::path temporary = path;
  temporary += std::string(kTemporaryInfix) + std::to_string(::getpid());
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) Fail("cannot create", temporary, errno);
  try {
    WriteAll(fd, data, size, temporary);
    if (::fsync(fd) != 0) Fail("cannot flush", temporary, errno);
  } catch (...) {
    ::close(fd);
    ::unlink(temporary.c_str());
    throw;
  }
  if (::close(fd) != 0) {
    const int error = errno;
    ::unlink(temporary.c_str());
    Fail("cannot flush", temporary, error);
  }
  if (std::rename(temporary.c_str(), path.c_str()) != 0) {
    const int error = errno;
    ::unlink(temporary.c_str());
    Fail("cannot rename " + temporary.string() + " to", path, error);
  }
  // The rename is durable once the directory is on disk too.
  const fs::path parent = path.has_parent_path() ? path.parent_path() : fs::path(".");
  const int dir = ::open(parent.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir >= 0) {
    ::fsync(dir);
    ::close(dir);
  }
}

bool IsAtomicTemporary(const fs::path& name) { return TemporaryPid(name.filename().string()) > 0; }

int RemoveStaleTemporaries(const fs::path& dir) {
  int removed = 0;
  std::error_code error;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir, error)) {
    const long pid = TemporaryPid(entry.path().filename().string());
    if (pid <= 0 || !entry.is_regular_file(error)) continue;
    if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;  // its writer still runs
    if (fs::remove(entry.path(), error)) ++removed;
  }
  return removed;
}

}  // namespace kestrel::util
