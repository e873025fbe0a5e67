#include "tools/bench/kernel_choice.h"

#include <stdexcept>

#include "kestrel/kernels/reference.h"

namespace kestrel::bench {

std::vector<const kernels::KernelTable*> AvailableKernelTables() {
  // Optimised tables are appended here as the runtime gains them (and this CPU has the ISA).
  return {&kernels::ReferenceKernels()};
}

const kernels::KernelTable& ChooseKernels(const std::string& name) {
  const std::vector<const kernels::KernelTable*> tables = AvailableKernelTables();
  if (name == "auto") return *tables.back();
  std::string names = "auto";
  for (const kernels::KernelTable* table : tables) {
    if (name == table->name) return *table;
    names += std::string(", ") + table->name;
  }
  throw std::invalid_argument("unknown kernels '" + name + "' (available here: " + names + ")");
}

}  // namespace kestrel::bench
