// A runtime Session on the host, opened in the runtime's order: load (verify) the model, measure
// the arena the session needs, allocate it, init the session. The one place host code (the CLI,
// bench/, tests, the trainer's recording session) writes that sequence; it depends only on the
// runtime and the standard library, so any of them may link it.
#ifndef KESTREL_TOOLS_HOST_HOST_SESSION_H_
#define KESTREL_TOOLS_HOST_HOST_SESSION_H_

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <string>

#include "kestrel/memory_planner.h"
#include "kestrel/model.h"
#include "kestrel/session.h"

namespace kestrel::host {

class HostSession {
 public:
  // Copies the `size` bytes of a model file into 64-byte aligned memory it owns (the runtime needs
  // 16; the file's buffers sit at multiples of 64), then loads, measures, allocates and inits.
  // Throws std::runtime_error "<what>: <code>: <message>" for a model that does not load, and
  // "<what>: memory plan: ..." or "<what>: session: ..." when a later step fails.
  // options.workers, when set, must outlive the session.
  HostSession(const uint8_t* bytes, size_t size, const SessionOptions& options, const std::string& what);
  // The same over any byte container (model_file::AlignedBytes, std::vector<uint8_t>).
  template <typename Bytes>
  HostSession(const Bytes& bytes, const SessionOptions& options, const std::string& what)
      : HostSession(bytes.data(), bytes.size(), options, what) {}
  // The session points into the model and the arena, and the model into the bytes.
  HostSession(const HostSession&) = delete;
  HostSession& operator=(const HostSession&) = delete;

  // The arena a session with `options` needs for `model` (Session::Measure, its scratch on the
  // heap), for a tool that reports it without running the model.
  static Status MeasureArena(const Model& model, const SessionOptions& options, MemoryReport* report);

  const Model& model() const { return model_; }
  Session& session() { return session_; }
  const Session& session() const { return session_; }
  size_t arena_bytes() const { return arena_bytes_; }

 private:
  struct Free {
    void operator()(uint8_t* p) const { std::free(p); }
  };
  using HeapBytes = std::unique_ptr<uint8_t, Free>;
  static HeapBytes AllocateAligned(size_t size);

  HeapBytes bytes_;
  Model model_;
  HeapBytes arena_;
  size_t arena_bytes_ = 0;
  Session session_;
};

// Throws std::runtime_error("<what>: <code>: <message>") when `status` is an error.
void CheckStatus(const Status& status, const std::string& what);

}  // namespace kestrel::host

#endif  // KESTREL_TOOLS_HOST_HOST_SESSION_H_
