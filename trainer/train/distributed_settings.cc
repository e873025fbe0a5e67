#include "trainer/train/distributed_settings.h"

#include <stdexcept>

namespace kestrel::train {
namespace {

// A whole decimal integer, or an error naming where it came from.
int ParseInt(const std::string& text, const std::string& source) {
  size_t used = 0;
  int value = 0;
  try {
    value = std::stoi(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size()) throw std::invalid_argument(source + ": '" + text + "' is not an integer");
  return value;
}

// An integer from the flag when given, else from the environment variable when set.
std::optional<int> IntSetting(const std::optional<int>& flag, const char* flag_name, const char* variable,
                              const std::function<const char*(const char*)>& environment, std::string* source) {
  if (flag) {
    *source = flag_name;
    return flag;
  }
  const char* value = environment(variable);
  if (value == nullptr || *value == '\0') return std::nullopt;
  *source = std::string(variable) + " (environment)";
  return ParseInt(value, *source);
}

void CheckPort(int port, const std::string& source) {
  if (port < 1 || port > 65535) {
    throw std::invalid_argument(source + ": port " + std::to_string(port) + " is outside 1..65535");
  }
}

}  // namespace

DistributedSettings ResolveDistributedSettings(const DistributedFlags& flags,
                                               const std::function<const char*(const char*)>& environment) {
  DistributedSettings s;
  std::string world_source = "the default";
  std::string rank_source = "the default";
  if (auto world = IntSetting(flags.world_size, "--world-size", "WORLD_SIZE", environment, &world_source)) {
    s.world_size = *world;
  }
  if (auto rank = IntSetting(flags.rank, "--rank", "RANK", environment, &rank_source)) s.rank = *rank;
  if (s.world_size < 1) {
    throw std::invalid_argument(world_source + ": the world size must be at least 1, got " +
                                std::to_string(s.world_size));
  }
  if (s.rank < 0 || s.rank >= s.world_size) {
    throw std::invalid_argument(rank_source + ": rank " + std::to_string(s.rank) + " is outside 0.." +
                                std::to_string(s.world_size - 1) + " (world size " + std::to_string(s.world_size) +
                                " from " + world_source + ")");
  }

  if (flags.master) {
    // HOST:PORT, the port after the last colon; [::1]:PORT for IPv6 addresses.
    const std::string& master = *flags.master;
    const size_t colon = master.rfind(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 == master.size()) {
      throw std::invalid_argument("--master: '" + master + "' is not HOST:PORT");
    }
    std::string host = master.substr(0, colon);
    if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
    s.master_addr = host;
    s.master_port = ParseInt(master.substr(colon + 1), "--master port");
    CheckPort(s.master_port, "--master");
  } else {
    if (const char* addr = environment("MASTER_ADDR"); addr != nullptr && *addr != '\0') s.master_addr = addr;
    if (const char* port = environment("MASTER_PORT"); port != nullptr && *port != '\0') {
      s.master_port = ParseInt(port, "MASTER_PORT (environment)");
      CheckPort(s.master_port, "MASTER_PORT (environment)");
    }
  }

  if (flags.timeout_s) {
    if (!(*flags.timeout_s > 0)) throw std::invalid_argument("--dist-timeout: must be > 0 seconds");
    s.timeout_s = *flags.timeout_s;
  }
  if (flags.backend) {
    if (*flags.backend != "auto" && *flags.backend != "gloo" && *flags.backend != "nccl") {
      throw std::invalid_argument("--dist-backend: '" + *flags.backend + "' is not auto, gloo or nccl");
    }
    s.backend = *flags.backend;
  }
  return s;
}

}  // namespace kestrel::train
