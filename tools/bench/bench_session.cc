#include "tools/bench/bench_session.h"

#include <stdexcept>

#include "kestrel/memory_planner.h"

namespace kestrel::bench {

void CheckStatus(const Status& status, const std::string& what) {
  if (!status.ok()) {
    throw std::runtime_error(what + ": " + StatusCodeName(status.code()) + ": " + status.message());
  }
}

BenchSession::BenchSession(const std::string& model_path, const SessionOptions& options)
    : bytes_(model_file::ReadFileAligned(model_path)) {
  CheckStatus(model_.Load(bytes_.data(), bytes_.size()), model_path);
  model_file::AlignedBytes scratch(MemoryPlan::BookkeepingBytes(model_));
  MemoryReport memory;
  CheckStatus(Session::Measure(model_, options, scratch.data(), scratch.size(), &memory), model_path + ": memory plan");
  arena_ = model_file::AlignedBytes(memory.arena_bytes);
  CheckStatus(session_.Init(model_, options, arena_.data(), arena_.size()), model_path + ": session");
}

}  // namespace kestrel::bench
