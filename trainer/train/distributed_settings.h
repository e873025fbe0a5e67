// Where one process sits in a data-parallel training group (trainer/train/training_group.h),
// from `kestrel train`'s flags and torch's environment variables. No libtorch here.
#ifndef KESTREL_TRAINER_TRAIN_DISTRIBUTED_SETTINGS_H_
#define KESTREL_TRAINER_TRAIN_DISTRIBUTED_SETTINGS_H_

#include <cstdlib>
#include <functional>
#include <optional>
#include <string>

namespace kestrel::train {

struct DistributedSettings {
  int world_size = 1;  // processes in the group; 1: one process, no group
  int rank = 0;        // this process, 0 .. world_size - 1; rank 0 serves the rendezvous and writes the run
  std::string master_addr = "127.0.0.1";  // rank 0's host name or address, as the others reach it
  int master_port = 29500;                // torch's default
  // The rendezvous and every collective give up after this long without an answer from a peer
  // (a peer that dies is noticed at once, from its closed connections).
  double timeout_s = 300;
  // "auto": NCCL for a CUDA device in a build that has it, Gloo otherwise; "gloo"; "nccl".
  std::string backend = "auto";

  bool enabled() const { return world_size > 1; }
};

// What the command line gave; unset fields come from the environment, then the defaults.
struct DistributedFlags {
  std::optional<int> world_size;
  std::optional<int> rank;
  std::optional<std::string> master;  // HOST:PORT, [IPv6]:PORT
  std::optional<double> timeout_s;
  std::optional<std::string> backend;
};

// Flags win over torch's variables WORLD_SIZE, RANK, MASTER_ADDR and MASTER_PORT (read through
// `environment`, std::getenv's contract). Throws std::invalid_argument naming the flag or the
// variable whose value is wrong (a rank outside the group, a port outside 1..65535, ...).
DistributedSettings ResolveDistributedSettings(
    const DistributedFlags& flags,
    const std::function<const char*(const char*)>& environment = [](const char* name) { return std::getenv(name); });

}  // namespace kestrel::train

#endif  // KESTREL_TRAINER_TRAIN_DISTRIBUTED_SETTINGS_H_
