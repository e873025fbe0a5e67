#include "trainer/util/cores.h"

#include <sched.h>

#include <algorithm>
#include <stdexcept>
#include <thread>

namespace kestrel::util {

int UsableCores() {
  cpu_set_t set;
  if (sched_getaffinity(0, sizeof(set), &set) == 0) return CPU_COUNT(&set);
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

int CheckedThreadCount(const std::string& name, int threads) {
  const int cores = UsableCores();
  if (threads < 0 || threads > cores) {
    throw std::invalid_argument(name + " " + std::to_string(threads) + ": this process may use " +
                                std::to_string(cores) + " cores; give 1 to " + std::to_string(cores) +
                                " (0: every core)");
  }
  return threads > 0 ? threads : cores;
}

}  // namespace kestrel::util
