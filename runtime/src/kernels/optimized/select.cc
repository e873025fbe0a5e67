// Kernel table selection (kestrel/kernels/select.h). The ISA tables exist where
// runtime/CMakeLists.txt built them (KESTREL_HAVE_*); CPU support is checked at run time where the
// platform can say (CPUID on x86, the hardware capabilities on AArch64 Linux).
#include <cstring>

#include "kernels/optimized/tables.h"
#include "kestrel/kernels/reference.h"
#include "kestrel/kernels/select.h"

#if defined(__aarch64__) && defined(__linux__) && !defined(__ARM_FEATURE_DOTPROD)
#include <sys/auxv.h>
#endif

namespace kestrel::kernels {
namespace {

struct Choice {
  KernelChoice choice;
  const char* name;
};
constexpr Choice kChoices[] = {
    {KernelChoice::kAuto, "auto"}, {KernelChoice::kReference, "reference"},
    {KernelChoice::kAvx2, "avx2"}, {KernelChoice::kAvx512Vnni, "avx512_vnni"},
    {KernelChoice::kNeon, "neon"}, {KernelChoice::kNeonDot, "neon_dot"},
};

constexpr KernelChoice kFastestFirst[] = {KernelChoice::kAvx512Vnni, KernelChoice::kAvx2, KernelChoice::kNeonDot,
                                          KernelChoice::kNeon};

// The table of an ISA choice when this build has it and the CPU runs it, else nullptr and why.
const KernelTable* IsaTable(KernelChoice choice, const char** why) {
  *why = "this build does not contain it (another target architecture)";
  switch (choice) {
    case KernelChoice::kAvx2:
#if defined(KESTREL_HAVE_AVX2)
      __builtin_cpu_init();
      if (__builtin_cpu_supports("avx2")) return &optimized::Avx2Kernels();
      *why = "the CPU lacks AVX2";
#endif
      return nullptr;
    case KernelChoice::kAvx512Vnni:
#if defined(KESTREL_HAVE_AVX512_VNNI)
      __builtin_cpu_init();
      if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
          __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512vnni")) {
        return &optimized::Avx512VnniKernels();
      }
      *why = "the CPU lacks AVX-512 F/BW/VL or VNNI";
#endif
      return nullptr;
    case KernelChoice::kNeon:
#if defined(KESTREL_HAVE_NEON)
      return &optimized::NeonKernels();  // Advanced SIMD is part of every AArch64 CPU
#else
      return nullptr;
#endif
    case KernelChoice::kNeonDot:
#if defined(KESTREL_HAVE_NEON_DOT)
#if defined(__ARM_FEATURE_DOTPROD)
      return &optimized::NeonDotKernels();  // the build targets CPUs with it
#elif defined(__linux__)
      if ((getauxval(AT_HWCAP) & HWCAP_ASIMDDP) != 0) return &optimized::NeonDotKernels();
      *why = "the CPU lacks the dot-product extension (no asimddp in HWCAP)";
#else
      *why = "the build does not target the dot-product extension and cannot ask the CPU";
#endif
#endif
      return nullptr;
    case KernelChoice::kAuto:
    case KernelChoice::kReference:
      break;
  }
  return nullptr;
}

}  // namespace

const char* KernelChoiceName(KernelChoice choice) {
  for (const Choice& c : kChoices) {
    if (c.choice == choice) return c.name;
  }
  return nullptr;
}

bool ParseKernelChoice(const char* name, KernelChoice* choice) {
  for (const Choice& c : kChoices) {
    if (std::strcmp(c.name, name) == 0) {
      *choice = c.choice;
      return true;
    }
  }
  return false;
}

bool KernelChoiceAvailable(KernelChoice choice) {
  const KernelTable* table = nullptr;
  return SelectKernels(choice, &table).ok();
}

Status SelectKernels(KernelChoice choice, const KernelTable** table) {
  const char* why = nullptr;
  switch (choice) {
    case KernelChoice::kReference:
      *table = &ReferenceKernels();
      return Status::Ok();
    case KernelChoice::kAuto:
      for (const KernelChoice isa : kFastestFirst) {
        if (const KernelTable* found = IsaTable(isa, &why)) {
          *table = found;
          return Status::Ok();
        }
      }
      *table = &ReferenceKernels();
      return Status::Ok();
    case KernelChoice::kAvx2:
    case KernelChoice::kAvx512Vnni:
    case KernelChoice::kNeon:
    case KernelChoice::kNeonDot:
      break;
  }
  const KernelTable* found = IsaTable(choice, &why);
  if (found == nullptr) {
    const char* name = KernelChoiceName(choice);
    return Status::Error(StatusCode::kUnsupported, "kernels '%s' are not available: %s", name != nullptr ? name : "?",
                         name != nullptr ? why : "unknown choice");
  }
  *table = found;
  return Status::Ok();
}

}  // namespace kestrel::kernels
