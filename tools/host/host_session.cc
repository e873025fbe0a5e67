#include "tools/host/host_session.h"

#include <algorithm>
#include <cstring>
#include <new>
#include <stdexcept>

namespace kestrel::host {

void CheckStatus(const Status& status, const std::string& what) {
  if (!status.ok()) {
    throw std::runtime_error(what + ": " + StatusCodeName(status.code()) + ": " + status.message());
  }
}

HostSession::HeapBytes HostSession::AllocateAligned(size_t size) {
  constexpr size_t kAlignment = 64;
  // aligned_alloc takes a non-zero multiple of the alignment.
  const size_t rounded = std::max(kAlignment, (size + kAlignment - 1) / kAlignment * kAlignment);
  HeapBytes bytes(static_cast<uint8_t*>(std::aligned_alloc(kAlignment, rounded)));
  if (!bytes) throw std::bad_alloc();
  return bytes;
}

Status HostSession::MeasureArena(const Model& model, const SessionOptions& options, MemoryReport* report) {
  const size_t scratch_bytes = MemoryPlan::BookkeepingBytes(model);
  const HeapBytes scratch = AllocateAligned(scratch_bytes);
  return Session::Measure(model, options, scratch.get(), scratch_bytes, report);
}

HostSession::HostSession(const uint8_t* bytes, size_t size, const SessionOptions& options, const std::string& what)
    : bytes_(AllocateAligned(size)) {
  if (size > 0) std::memcpy(bytes_.get(), bytes, size);
  CheckStatus(model_.Load(bytes_.get(), size), what);
  MemoryReport memory;
  CheckStatus(MeasureArena(model_, options, &memory), what + ": memory plan");
  arena_bytes_ = memory.arena_bytes;
  arena_ = AllocateAligned(arena_bytes_);
  CheckStatus(session_.Init(model_, options, arena_.get(), arena_bytes_), what + ": session");
}

}  // namespace kestrel::host
