// Where a conv micro-kernel (isa_*.h, MultiplyAccumulate) reads its pixels' depth values.
//
// Depth index k = 4 (r * run_groups + g) + j of pixel n is at
//   data[n * pixel_stride + r * run_stride + 4 g + j],   r < runs, g < run_groups, j < 4,
// matching weight group r * run_groups + g: the weights of a block are read straight through.
// An im2col panel is one run per pixel, pixel_stride = Isa::kPanelStride (a compile-time
// constant, so the kernel's addresses are immediate offsets). conv_driver.h's direct path reads
// a band of the input instead: one run per kernel row, run_stride = the band's row length and
// pixel_stride = stride_w * channels, so the receptive fields are never copied.
#ifndef KESTREL_KERNELS_OPTIMIZED_PANEL_RUNS_H_
#define KESTREL_KERNELS_OPTIMIZED_PANEL_RUNS_H_

#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace kestrel::kernels::optimized {
namespace {  // internal linkage: every ISA translation unit keeps its own copy (see conv_driver.h)

template <typename Element, typename PixelStride>
struct PanelRuns {
  const Element* data = nullptr;
  PixelStride pixel_stride{};  // elements; std::integral_constant for a panel, ptrdiff_t for a band
  int32_t runs = 1;
  int32_t run_groups = 0;    // groups of 4 depth values per run
  ptrdiff_t run_stride = 0;  // elements from one run to the next
};

// The pixel stride of an im2col panel row.
template <ptrdiff_t kStride>
using FixedStride = std::integral_constant<ptrdiff_t, kStride>;

}  // namespace
}  // namespace kestrel::kernels::optimized

#endif  // KESTREL_KERNELS_OPTIMIZED_PANEL_RUNS_H_
