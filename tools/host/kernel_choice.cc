#include "tools/host/kernel_choice.h"

#include <stdexcept>

namespace kestrel::host {

std::vector<const kernels::KernelTable*> AvailableKernelTables() {
  using kernels::KernelChoice;
  std::vector<const kernels::KernelTable*> tables;
  const kernels::KernelTable* fastest = nullptr;
  const kernels::KernelTable* table = nullptr;
  if (!kernels::SelectKernels(KernelChoice::kAuto, &fastest).ok()) return tables;
  // Slowest first; the table `auto` picks goes last whatever its place in this list.
  for (const KernelChoice choice : {KernelChoice::kReference, KernelChoice::kAvx2, KernelChoice::kAvx512Vnni,
                                    KernelChoice::kNeon, KernelChoice::kNeonDot}) {
    if (kernels::SelectKernels(choice, &table).ok() && table != fastest) tables.push_back(table);
  }
  tables.push_back(fastest);
  return tables;
}

std::string KernelNamesHelp() {
  std::string names = "auto";
  for (const kernels::KernelTable* table : AvailableKernelTables()) names += std::string("|") + table->name;
  return names;
}

kernels::KernelChoice ChooseKernels(const std::string& name) {
  kernels::KernelChoice choice;
  if (!kernels::ParseKernelChoice(name.c_str(), &choice)) {
    throw std::invalid_argument("unknown kernels '" + name + "' (available here: " + KernelNamesHelp() + ")");
  }
  const kernels::KernelTable* table = nullptr;
  const Status status = kernels::SelectKernels(choice, &table);
  if (!status.ok()) {
    throw std::invalid_argument(std::string(status.message()) + " (available here: " + KernelNamesHelp() + ")");
  }
  return choice;
}

std::unique_ptr<ThreadPool> MakeWorkers(int threads) {
  if (threads < 1) throw std::invalid_argument("threads must be >= 1, got " + std::to_string(threads));
  return threads == 1 ? nullptr : std::make_unique<ThreadPool>(threads);
}

}  // namespace kestrel::host
