// A Kestrel session over a model file, with its bytes and arena, for the benchmark tools.
#ifndef KESTREL_TOOLS_BENCH_BENCH_SESSION_H_
#define KESTREL_TOOLS_BENCH_BENCH_SESSION_H_

#include <string>

#include "kestrel/model.h"
#include "kestrel/session.h"
#include "trainer/model_file/model_file.h"

namespace kestrel::bench {

class BenchSession {
 public:
  // Loads (and verifies) the model, plans the arena, inits the session. Throws std::runtime_error
  // with the file name and the runtime's message.
  BenchSession(const std::string& model_path, const SessionOptions& options);
  BenchSession(const BenchSession&) = delete;
  BenchSession& operator=(const BenchSession&) = delete;

  const model_file::AlignedBytes& bytes() const { return bytes_; }
  const Model& model() const { return model_; }
  Session& session() { return session_; }
  size_t arena_bytes() const { return arena_.size(); }

 private:
  model_file::AlignedBytes bytes_;
  Model model_;
  model_file::AlignedBytes arena_;
  Session session_;
};

// Throws std::runtime_error("<what>: <code>: <message>") when `status` is an error.
void CheckStatus(const Status& status, const std::string& what);

}  // namespace kestrel::bench

#endif  // KESTREL_TOOLS_BENCH_BENCH_SESSION_H_
