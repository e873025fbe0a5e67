// gemmlowp's fixedpoint.h (and its SSE4.1 or NEON specialisation, whichever the translation
// unit's flags select) with internal linkage: a private copy in every ISA translation unit.
//
// Why: included normally, its inline functions and template instantiations are weak symbols
// shared by every object that uses them, and the linker keeps one copy. An ISA file is compiled
// with wider flags (-mavx512f) than the reference kernels, so the copy kept could be one with
// AVX-512 instructions, then run by the reference or AVX2 path on a CPU without them (the
// reason conv_driver.h keeps everything in an anonymous namespace). Wrapped here in this
// namespace's anonymous namespace, every gemmlowp function is local to its translation unit.
//
// This works because fixedpoint.h's own includes (standard headers, the intrinsics headers and
// detect_platform.h's macros) are included first, outside the namespace, so their include
// guards make them empty inside it; fixedpoint.h must not have been included before (the #error
// below), or the wrap would be empty and the names would silently be the global, shared ones.
#ifndef KESTREL_KERNELS_OPTIMIZED_GEMMLOWP_LOCAL_H_
#define KESTREL_KERNELS_OPTIMIZED_GEMMLOWP_LOCAL_H_

#ifdef GEMMLOWP_INTERNAL_FIXEDPOINT_H_
#error "gemmlowp/fixedpoint/fixedpoint.h was included before gemmlowp_local.h: its functions would be shared"
#endif

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <limits>

#if defined(__SSE4_1__)
#include <smmintrin.h>
#elif defined(__ARM_NEON)
#include <arm_neon.h>
#endif

namespace kestrel::kernels::optimized {
namespace {  // internal linkage (see above)
#include "gemmlowp/fixedpoint/fixedpoint.h"
}  // namespace
}  // namespace kestrel::kernels::optimized

#endif  // KESTREL_KERNELS_OPTIMIZED_GEMMLOWP_LOCAL_H_
