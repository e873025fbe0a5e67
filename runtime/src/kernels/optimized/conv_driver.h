// The optimised convolution and fully connected layer, written once for every ISA (gemmlowp's
// pattern): this file holds the algorithm (work split, im2col panels, depth chunks, the output
// pipeline) and each isa_*.h supplies the primitives (panel conversion, the multiply-accumulate
// micro-kernel, the requantization lanes' primitives for requant_lanes.h, stores). Included,
// through kernel_table.h and lstm_driver.h, only by the per-ISA kernels_*.cc files, which are
// compiled with that ISA's flags.
//
// The computation, for output pixel p and channel o (docs/integer-arithmetic.md, "Conv 2D"):
//   acc = bias[o] + sum over the taps inside the input of (x - z) * w
// Padding taps are given the value z instead of being skipped, so every pixel sums over the same
// Kp depth values and the zero point folds into one per-channel constant:
//   acc = bias[o] - (z + d) * sum[o] + sum over all k of (x'[k] + d) * w[o][k]
// where x' is the input with z in the padding, d = Isa::kZeroPointOffset (128 where the dot
// product instruction wants unsigned bytes: x + 128 = x ^ 0x80 fits uint8, else 0) and sum[o]
// is the packed layout's channel sum. Weights that pad the layout are zero, so what the panel
// holds at those depths never matters. Every term is an integer and int32 addition is exact
// under the verifier's accumulator bound (|bias| + K * 255 * 128 < 2^31 for the K = KH * KW * I
// real depths, which also bounds (z + d) * sum[o] and the sum itself), in any order: every ISA, every tile size and
// every thread split gives the reference's accumulator, and the requantization lanes reproduce
// MultiplyByQuantizedMultiplier bit for bit.
//
// Work: output pixels in tiles of Isa::kTilePixels (row-major over the whole output, so a tile
// may span rows), output channels in blocks of 16, Isa::kTileBlocks blocks per micro-kernel call.
// For each pixel tile the receptive fields are copied into a panel (im2col: one row of
// Isa::kPanelStride elements per pixel, converted to the ISA's panel type); depths beyond
// kPanelDepth are processed in chunks, refilling the panel. Where the kernel rows are short (the
// 7x7 stem on 3 channels: 21 values), the direct path instead converts whole input rows once
// into a band and the micro-kernel reads the receptive fields there in place (panel_runs.h).
// Tasks are contiguous ranges of pixel tiles crossed with ranges of channel tiles, so they write
// disjoint outputs. A task's panel or band, accumulators and block constants live in its
// thread's slot of the Workspace (ConvTaskScratch), in the arena, not on the stack.
//
// Everything here and in the isa_*.h headers sits in an anonymous namespace: the same inline
// function compiled with -mavx512f in one file and without it in another must not be merged by
// the linker, or AVX-512 code could run on a CPU without it.
#ifndef KESTREL_KERNELS_OPTIMIZED_CONV_DRIVER_H_
#define KESTREL_KERNELS_OPTIMIZED_CONV_DRIVER_H_

#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "kernels/optimized/panel_runs.h"
#include "kernels/optimized/parallel.h"
#include "kernels/optimized/requant_lanes.h"
#include "kestrel/kernels/kernel_types.h"
#include "kestrel/kernels/packed_layout.h"
#include "kestrel/kernels/reference.h"

namespace kestrel::kernels::optimized {
namespace {  // internal linkage: every ISA translation unit keeps its own copy (see conv_driver.h)

// Depth values per panel row and chunk: a multiple of 16, so chunks start on whole groups of 4
// groups (what NEON's by-element dot product steps through).
constexpr int64_t kPanelDepth = 2048;

// The direct path (DirectConvTask) is taken where an im2col copy would move only short runs:
// kernel rows of at most kDirectMaxRowValues values: short rows (the stem, the 5x5 branches) gain
// from the band, the 3x3 layers on wide inputs lose (the panel keeps their reads in fewer cache
// lines); the measurements behind the bound are in docs/results/benchmark/README.md.
constexpr int64_t kDirectMaxRowValues = 256;
constexpr size_t kDirectBandBytes = 24 * 1024;

// One conv (or FC) call, as the tasks see it.
struct ConvProblem {
  // Input: NHWC view, and the window geometry.
  const int8_t* input = nullptr;
  int32_t in_h = 0, in_w = 0, in_c = 0;
  ptrdiff_t in_pixel_stride = 0;
  bool dense_input = false;  // pixel_stride == channels: the taps of a kernel row are contiguous
  int32_t kernel_h = 0, kernel_w = 0;
  int32_t stride_h = 0, stride_w = 0, pad_top = 0, pad_left = 0;
  int32_t input_zero_point = 0;
  // Weights in the BLOCKED_16X4 layout.
  PackedLayout layout;
  int64_t row_values = 0;  // KW * I
  const int8_t* weights = nullptr;
  const int32_t* sums = nullptr;
  const int32_t* bias = nullptr;
  int32_t out_c = 0;
  // Output: int8 or int32 elements, pixel (y, x) at (y * out_w + x) * out_pixel_stride.
  void* output = nullptr;
  int32_t out_h = 0, out_w = 0;
  ptrdiff_t out_pixel_stride = 0;
  const Requantization* requant = nullptr;
  // clamp(v + zp, min, max) = clamp(v, min - zp, max - zp) + zp; the bounds saturated to int32
  // keep the int32 sum exact (see ClampBounds).
  int32_t clamp_low = 0, clamp_high = 0;
  // Work split.
  int64_t pixels = 0;
  int64_t pixel_tiles = 0;
  int64_t channel_tiles = 0;
  int64_t chunks = 0;
  int32_t pixel_parts = 1, channel_parts = 1;
  const Workspace* workspace = nullptr;
  // The direct path (ChooseDirect): tiles per output row, band row length in panel elements,
  // output rows per band.
  bool direct = false;
  // A 1 x 1 convolution with stride 1 and no padding on a dense input in one depth chunk: output
  // pixel q's receptive field is input pixel q's I channels (FillPointwisePanelRow).
  bool pointwise = false;
  int64_t row_tiles = 0;
  int64_t band_row = 0;
  int64_t band_out_rows = 0;
};

// Per block of 16 output channels: the folded bias and the lanes' requantization pairs.
// Channels past O get harmless in-range values; their results are never stored.
struct BlockConstants {
  int32_t bias[kPackedBlockChannels];
  int32_t multiplier[kPackedBlockChannels];
  int32_t shift[kPackedBlockChannels];
  int32_t count;  // real channels
};

inline void ComputeBlockConstants(const ConvProblem& p, int64_t block, int32_t zero_point_offset, BlockConstants* c) {
  const int64_t first = block * kPackedBlockChannels;
  const int64_t left = p.out_c - first;
  c->count = static_cast<int32_t>(left < kPackedBlockChannels ? left : kPackedBlockChannels);
  // |z| <= 255 and |sum| <= 127 Kp: the product and the difference stay inside the bound above.
  const int32_t z = p.input_zero_point + zero_point_offset;
  const Requantization& r = *p.requant;
  for (int32_t lane = 0; lane < kPackedBlockChannels; ++lane) {
    const int64_t o = lane < c->count ? first + lane : first;
    const int64_t q = r.count == 1 ? 0 : o;
    const int32_t bias = p.bias != nullptr ? p.bias[o] : 0;
    c->bias[lane] = lane < c->count ? bias - z * p.sums[o] : 0;
    c->multiplier[lane] = r.multiplier[q];
    c->shift[lane] = r.shift[q];
  }
}

// Output stage of one block for the n pixels of a tile: acc[n][16] + bias, requantized, stored
// to out + i * p.out_pixel_stride (out: the block's first channel of the tile's first pixel; a
// tile's pixels are consecutive output pixels).
template <class Isa, typename Out>
void StoreBlock(const ConvProblem& p, const int32_t* acc, int32_t n, Out* out, const BlockConstants& c) {
  using Vec = typename Isa::Int32Vec;
  for (int32_t v = 0; v < c.count; v += Isa::kLanes) {
    const int32_t lanes = c.count - v < Isa::kLanes ? c.count - v : Isa::kLanes;
    const Vec bias = Isa::Load(c.bias + v);
    WithRequantization<Isa, std::is_same<Out, int8_t>::value>(
        c.multiplier + v, c.shift + v, p.requant->output_zero_point, p.clamp_low, p.clamp_high, [&](auto requantize) {
          for (int32_t i = 0; i < n; ++i) {
            const Vec x = Isa::Add(Isa::Load(acc + i * kPackedBlockChannels + v), bias);
            Isa::Store(out + i * p.out_pixel_stride + v, requantize(x), lanes);
          }
        });
  }
}

// Fills panel elements [r_begin, r_end) of kernel row ky (row-local depth r: the (kx, i) run,
// then zeros up to R) for the receptive field starting at input (y0, x0).
template <class Isa>
void FillKernelRow(const ConvProblem& p, int64_t y0, int64_t x0, int64_t ky, int64_t r_begin, int64_t r_end,
                   typename Isa::PanelElement* out) {
  using Element = typename Isa::PanelElement;
  const Element pad = Isa::ToPanel(static_cast<int8_t>(p.input_zero_point));
  const int64_t iy = y0 + ky;
  const int64_t in_c = p.in_c;
  // Row-local depths [inside_begin, inside_end) are taps inside the input columns.
  int64_t inside_begin = 0, inside_end = 0;
  if (iy >= 0 && iy < p.in_h) {
    const int64_t kx_begin = x0 < 0 ? -x0 : 0;
    int64_t kx_end = p.in_w - x0;
    if (kx_end > p.kernel_w) kx_end = p.kernel_w;
    if (kx_end > kx_begin) {
      inside_begin = kx_begin * in_c;
      inside_end = kx_end * in_c;
    }
  }
  int64_t r = r_begin;
  auto fill_until = [&](int64_t end, Element value) {
    if (end > r_end) end = r_end;
    if (end > r) {
      Isa::FillPanel(out + (r - r_begin), value, end - r);
      r = end;
    }
  };
  if (inside_end > inside_begin) {
    fill_until(inside_begin, pad);
    int64_t end = inside_end < r_end ? inside_end : r_end;
    if (end > r) {
      const int8_t* row = p.input + iy * p.in_w * p.in_pixel_stride;
      if (p.dense_input) {
        // (x0 + kx) * I + i = x0 * I + r: one contiguous run.
        Isa::CopyToPanel(out + (r - r_begin), row + (x0 * in_c + r), end - r);
        r = end;
      } else {
        int64_t kx = r / in_c;
        int64_t i = r - kx * in_c;
        while (r < end) {
          const int64_t n = in_c - i < end - r ? in_c - i : end - r;
          Isa::CopyToPanel(out + (r - r_begin), row + ((x0 + kx) * p.in_pixel_stride + i), n);
          r += n;
          ++kx;
          i = 0;
        }
      }
    }
  }
  fill_until(p.row_values, pad);
  fill_until(p.layout.row_depth, Element{0});
}

// Fills one panel row with depths [k_begin, k_end) of output pixel (oy, ox), then zeros up to
// the next multiple of 16 (read by micro-kernels that step 4 groups at a time; the weights
// there are zero).
template <class Isa>
void FillPanelRow(const ConvProblem& p, int64_t oy, int64_t ox, int64_t k_begin, int64_t k_end,
                  typename Isa::PanelElement* out) {
  const int64_t y0 = oy * p.stride_h - p.pad_top;
  const int64_t x0 = ox * p.stride_w - p.pad_left;
  const int64_t row_depth = p.layout.row_depth;
  const int64_t filled = k_end - k_begin;
  const int64_t padded = (filled + 15) / 16 * 16;
  if (k_begin == 0 && k_end == p.layout.depth && p.dense_input && y0 >= 0 && y0 + p.kernel_h <= p.in_h && x0 >= 0 &&
      x0 + p.kernel_w <= p.in_w) {
    // The whole window inside a dense input (most pixels): one contiguous run per kernel row.
    // Where the input and the panel row go on far enough, each run is copied in whole vectors
    // (Isa::CopyToPanelRounded), running into the row's zero-weight padding and the start of the
    // next run, which its own copy then overwrites: no masked or scalar tail per row.
    const int8_t* row = p.input + (y0 * p.in_w + x0) * p.in_c;
    const ptrdiff_t input_row = ptrdiff_t{p.in_w} * p.in_c;
    const int64_t rounded = (p.row_values + Isa::kCopyGranule - 1) / Isa::kCopyGranule * Isa::kCopyGranule;
    const bool rounded_fits = ((y0 + p.kernel_h - 1) * p.in_w + x0) * p.in_c + rounded <= input_row * p.in_h &&
                              (p.kernel_h - 1) * row_depth + rounded <= Isa::kPanelStride;
    for (int64_t ky = 0; ky < p.kernel_h; ++ky, row += input_row, out += row_depth) {
      if (rounded_fits) {
        Isa::CopyToPanelRounded(out, row, p.row_values);
      } else {
        Isa::CopyToPanel(out, row, p.row_values);
        Isa::FillPanel(out + p.row_values, typename Isa::PanelElement{0}, row_depth - p.row_values);
      }
    }
    Isa::FillPanel(out, typename Isa::PanelElement{0}, padded - filled);
    return;
  }
  int64_t ky = k_begin / row_depth;
  int64_t r = k_begin - ky * row_depth;
  for (int64_t k = k_begin; k < k_end; ++ky, r = 0) {
    const int64_t r_end = k_end - k < row_depth - r ? r + (k_end - k) : row_depth;
    FillKernelRow<Isa>(p, y0, x0, ky, r, r_end, out + (k - k_begin));
    k += r_end - r;
  }
  Isa::FillPanel(out + filled, typename Isa::PanelElement{0}, padded - filled);
}

// FillPanelRow for a pointwise problem (ConvProblem::pointwise): pixel q's channels, in whole
// vectors where the input goes on far enough (running into zero weights), then zeros up to the
// next multiple of 16.
template <class Isa>
void FillPointwisePanelRow(const ConvProblem& p, int64_t pixel, typename Isa::PanelElement* out) {
  const int64_t in_c = p.in_c;
  const int64_t rounded = (in_c + Isa::kCopyGranule - 1) / Isa::kCopyGranule * Isa::kCopyGranule;
  const int64_t padded = (p.layout.depth + 15) / 16 * 16;
  const int8_t* channels = p.input + pixel * in_c;
  int64_t written = in_c;
  if (pixel * in_c + rounded <= p.pixels * in_c && rounded <= Isa::kPanelStride) {
    Isa::CopyToPanelRounded(out, channels, in_c);
    written = rounded;
  } else {
    Isa::CopyToPanel(out, channels, in_c);
  }
  if (padded > written) Isa::FillPanel(out + written, typename Isa::PanelElement{0}, padded - written);
}

// Micro-kernel selection: Isa::MultiplyAccumulate<M, N> for 1 <= M <= kTileBlocks blocks and
// 1 <= N <= kTilePixels pixels, reading a panel (FixedStride) or a band (ptrdiff_t).
template <class Isa, typename PixelStride>
using MacFunction = void (*)(const PanelRuns<typename Isa::PanelElement, PixelStride>& source, const int8_t* weights,
                             ptrdiff_t block_bytes, int32_t* acc, bool accumulate);

template <class Isa, typename PixelStride, int M, int N = Isa::kTilePixels>
struct MacForPixels {
  static MacFunction<Isa, PixelStride> Get(int32_t n) {
    return n == N ? &Isa::template MultiplyAccumulate<M, N, PixelStride>
                  : MacForPixels<Isa, PixelStride, M, N - 1>::Get(n);
  }
};
template <class Isa, typename PixelStride, int M>
struct MacForPixels<Isa, PixelStride, M, 0> {
  static MacFunction<Isa, PixelStride> Get(int32_t) { return nullptr; }
};
template <class Isa, typename PixelStride, int M = Isa::kTileBlocks>
struct MacForTile {
  static MacFunction<Isa, PixelStride> Get(int32_t m, int32_t n) {
    return m == M ? MacForPixels<Isa, PixelStride, M>::Get(n) : MacForTile<Isa, PixelStride, M - 1>::Get(m, n);
  }
};
template <class Isa, typename PixelStride>
struct MacForTile<Isa, PixelStride, 0> {
  static MacFunction<Isa, PixelStride> Get(int32_t, int32_t) { return nullptr; }
};

// Channel tiles per task at most (RunConv splits the channels further when there are more), so
// that the task's block constants have a bound.
constexpr int64_t kMaxTaskChannelTiles = 16;

constexpr size_t AlignTo64(size_t bytes) { return (bytes + 63) / 64 * 64; }

// A conv task's memory, carved from its thread's Workspace slot: the accumulators of one tile,
// the block constants of its channels, and the panel (im2col path) or band (direct path).
template <class Isa>
struct ConvTaskScratch {
  using Element = typename Isa::PanelElement;
  static constexpr size_t kAccBytes =
      AlignTo64(sizeof(int32_t) * Isa::kTileBlocks * Isa::kTilePixels * kPackedBlockChannels);
  static constexpr size_t kConstantsBytes = AlignTo64(sizeof(BlockConstants) * kMaxTaskChannelTiles * Isa::kTileBlocks);
  static constexpr size_t kPanelBytes = sizeof(Element) * Isa::kTilePixels * Isa::kPanelStride;
  static constexpr size_t kRowsBytes = AlignTo64(kPanelBytes > kDirectBandBytes ? kPanelBytes : kDirectBandBytes);
  static constexpr size_t kBytes = kAccBytes + kConstantsBytes + kRowsBytes;

  int32_t* acc;
  BlockConstants* constants;
  Element* rows;  // the panel or the band

  explicit ConvTaskScratch(uint8_t* slot)
      : acc(reinterpret_cast<int32_t*>(slot)),
        constants(reinterpret_cast<BlockConstants*>(slot + kAccBytes)),
        rows(reinterpret_cast<Element*>(slot + kAccBytes + kConstantsBytes)) {}
};

// A task's share: pixel tiles crossed with channel tiles, and the block constants of its channels.
struct TaskWork {
  Range tiles;
  Range channel_tiles;
  int64_t first_block;
};

template <class Isa>
TaskWork StartTask(const ConvProblem& p, int32_t task, BlockConstants* constants) {
  constexpr int64_t kM = Isa::kTileBlocks;
  TaskWork work;
  work.tiles = PartOf(p.pixel_tiles, p.pixel_parts, task / p.channel_parts);
  work.channel_tiles = PartOf(p.channel_tiles, p.channel_parts, task % p.channel_parts);
  work.first_block = work.channel_tiles.begin * kM;
  const int64_t end_block =
      work.channel_tiles.end * kM < p.layout.blocks ? work.channel_tiles.end * kM : p.layout.blocks;
  for (int64_t b = work.first_block; b < end_block; ++b) {
    ComputeBlockConstants(p, b, Isa::kZeroPointOffset, &constants[b - work.first_block]);
  }
  return work;
}

// The task's channel tiles for the n pixels of one tile (outputs from tile_out on) whose depth
// values `source` points at: the micro-kernel over the depth chunks (refill(chunk) loads chunk
// into the source first when there are several), then the output stage of each block.
template <class Isa, typename Out, typename PixelStride, typename Refill>
void RunTile(const ConvProblem& p, const TaskWork& work, const BlockConstants* constants,
             const PanelRuns<typename Isa::PanelElement, PixelStride>& source, int32_t n, Out* tile_out, int32_t* acc,
             Refill&& refill) {
  constexpr int32_t kM = Isa::kTileBlocks;
  for (int64_t ct = work.channel_tiles.begin; ct < work.channel_tiles.end; ++ct) {
    const int64_t block = ct * kM;
    const int32_t m = static_cast<int32_t>(p.layout.blocks - block < kM ? p.layout.blocks - block : kM);
    const MacFunction<Isa, PixelStride> mac = MacForTile<Isa, PixelStride>::Get(m, n);
    const int8_t* weights = p.weights + block * p.layout.block_bytes;
    for (int64_t chunk = 0; chunk < p.chunks; ++chunk) {
      if (p.chunks > 1) refill(chunk);
      mac(source, weights + chunk * (kPanelDepth / kPackedGroupDepth) * kPackedGroupBytes, p.layout.block_bytes, acc,
          chunk > 0);
    }
    for (int32_t b = 0; b < m; ++b) {
      StoreBlock<Isa>(p, acc + b * n * kPackedBlockChannels, n, tile_out + (block + b) * kPackedBlockChannels,
                      constants[block + b - work.first_block]);
    }
  }
}

// The im2col path: tiles of kTilePixels consecutive output pixels (row-major over the whole
// output), their receptive fields copied into the task's panel.
template <class Isa, typename Out>
void PanelConvTask(void* context, int32_t task, int32_t thread) {
  const ConvProblem& p = *static_cast<const ConvProblem*>(context);
  constexpr int32_t kN = Isa::kTilePixels;
  constexpr int64_t kStride = Isa::kPanelStride;
  const ConvTaskScratch<Isa> scratch(p.workspace->TaskScratch(thread));
  typename Isa::PanelElement* const panel = scratch.rows;
  int32_t* const acc = scratch.acc;
  BlockConstants* const constants = scratch.constants;
  const TaskWork work = StartTask<Isa>(p, task, constants);
  PanelRuns<typename Isa::PanelElement, FixedStride<kStride>> source;
  source.data = panel;
  const int64_t depth = p.layout.depth;
  for (int64_t tile = work.tiles.begin; tile < work.tiles.end; ++tile) {
    const int64_t first = tile * kN;
    const int32_t n = static_cast<int32_t>(p.pixels - first < kN ? p.pixels - first : kN);
    Out* tile_out = static_cast<Out*>(p.output) + first * p.out_pixel_stride;
    auto fill = [&](int64_t chunk) {
      const int64_t k_begin = chunk * kPanelDepth;
      const int64_t k_end = depth - k_begin < kPanelDepth ? depth : k_begin + kPanelDepth;
      for (int32_t i = 0; i < n; ++i) {
        const int64_t pixel = first + i;
        if (p.pointwise) {
          FillPointwisePanelRow<Isa>(p, pixel, panel + i * kStride);
        } else {
          FillPanelRow<Isa>(p, pixel / p.out_w, pixel % p.out_w, k_begin, k_end, panel + i * kStride);
        }
      }
      source.run_groups = static_cast<int32_t>((k_end - k_begin) / kPackedGroupDepth);
    };
    if (p.chunks == 1) fill(0);
    RunTile<Isa>(p, work, constants, source, n, tile_out, acc, fill);
  }
}

// The direct path (ConvProblem::direct): the micro-kernel reads the receptive fields in place
// from a band of whole input rows, converted to the panel type once, with the padding written
// out (pad_left columns on the left; rows and columns outside the input hold the zero point).
// Kernel row ky of output pixel (oy, ox) is the run at band row (oy - first) * stride_h + ky,
// element ox * stride_w * I: its KW * I values and then R - KW * I more, which meet zero
// weights. Tiles are kTilePixels pixels of one output row, so that a tile's pixels are one
// stride apart.
template <class Isa>
void FillBand(const ConvProblem& p, int64_t first_row, int64_t end_row, typename Isa::PanelElement* band) {
  using Element = typename Isa::PanelElement;
  const Element pad = Isa::ToPanel(static_cast<int8_t>(p.input_zero_point));
  const int64_t rows = (end_row - 1 - first_row) * p.stride_h + p.kernel_h;
  const int64_t row_in_c = int64_t{p.in_w} * p.in_c;
  const int64_t left_pad = int64_t{p.pad_left} * p.in_c < p.band_row ? int64_t{p.pad_left} * p.in_c : p.band_row;
  const int64_t inside = row_in_c < p.band_row - left_pad ? row_in_c : p.band_row - left_pad;
  for (int64_t j = 0; j < rows; ++j, band += p.band_row) {
    const int64_t iy = first_row * p.stride_h - p.pad_top + j;
    if (iy < 0 || iy >= p.in_h) {
      Isa::FillPanel(band, pad, p.band_row);
      continue;
    }
    Isa::FillPanel(band, pad, left_pad);
    Isa::CopyToPanel(band + left_pad, p.input + iy * row_in_c, inside);
    Isa::FillPanel(band + left_pad + inside, pad, p.band_row - left_pad - inside);
  }
}

template <class Isa, typename Out>
void DirectConvTask(void* context, int32_t task, int32_t thread) {
  const ConvProblem& p = *static_cast<const ConvProblem*>(context);
  constexpr int32_t kN = Isa::kTilePixels;
  const ConvTaskScratch<Isa> scratch(p.workspace->TaskScratch(thread));
  typename Isa::PanelElement* const band = scratch.rows;
  int32_t* const acc = scratch.acc;
  BlockConstants* const constants = scratch.constants;
  const TaskWork work = StartTask<Isa>(p, task, constants);
  if (work.tiles.begin >= work.tiles.end) return;
  PanelRuns<typename Isa::PanelElement, ptrdiff_t> source;
  source.pixel_stride = ptrdiff_t{p.stride_w} * p.in_c;
  source.runs = p.kernel_h;
  source.run_groups = static_cast<int32_t>(p.layout.row_depth / kPackedGroupDepth);
  source.run_stride = p.band_row;
  const int64_t last_row = (work.tiles.end - 1) / p.row_tiles;
  int64_t band_first = 0, band_end = 0;  // the output rows whose fields the band holds
  for (int64_t tile = work.tiles.begin; tile < work.tiles.end; ++tile) {
    const int64_t oy = tile / p.row_tiles;
    const int64_t ox = (tile - oy * p.row_tiles) * kN;
    const int32_t n = static_cast<int32_t>(p.out_w - ox < kN ? p.out_w - ox : kN);
    if (oy >= band_end) {
      band_first = oy;
      band_end = oy + p.band_out_rows <= last_row + 1 ? oy + p.band_out_rows : last_row + 1;
      FillBand<Isa>(p, band_first, band_end, band);
    }
    Out* tile_out = static_cast<Out*>(p.output) + (oy * p.out_w + ox) * p.out_pixel_stride;
    source.data = band + (oy - band_first) * p.stride_h * p.band_row + ox * source.pixel_stride;
    RunTile<Isa>(p, work, constants, source, n, tile_out, acc, [](int64_t) {});
  }
}

// The clamp bounds relative to the zero point (see ConvProblem).
inline void ClampBounds(const Requantization& r, int32_t* low, int32_t* high) {
  const int64_t lo = int64_t{r.output_min} - r.output_zero_point;
  const int64_t hi = int64_t{r.output_max} - r.output_zero_point;
  *low = static_cast<int32_t>(lo < INT32_MIN ? INT32_MIN : (lo > INT32_MAX ? INT32_MAX : lo));
  *high = static_cast<int32_t>(hi < INT32_MIN ? INT32_MIN : (hi > INT32_MAX ? INT32_MAX : hi));
}

// Sets p.direct (and the band geometry) where the direct path applies: one depth chunk, a dense
// input, several kernel rows of few values, kernel rows a whole number of the micro-kernel's
// group steps, and the fields of one output row fitting the band.
template <class Isa>
void ChooseDirect(ConvProblem& p) {
  p.direct = false;
  const int64_t run_groups = p.layout.row_depth / kPackedGroupDepth;
  if (p.chunks != 1 || !p.dense_input || p.kernel_h < 2 || p.row_values > kDirectMaxRowValues ||
      run_groups % Isa::kGroupStep != 0) {
    return;
  }
  // Row length: the last pixel's run starts at (out_w - 1) * stride_w * I and reads R elements;
  // rounded up to 64 bytes so that rows start on cache lines.
  constexpr int64_t kRowAlign = 64 / sizeof(typename Isa::PanelElement);
  const int64_t needed = (int64_t{p.out_w} - 1) * p.stride_w * p.in_c + p.layout.row_depth;
  p.band_row = (needed + kRowAlign - 1) / kRowAlign * kRowAlign;
  const int64_t band_rows = static_cast<int64_t>(kDirectBandBytes / sizeof(typename Isa::PanelElement)) / p.band_row;
  if (band_rows < p.kernel_h) return;
  p.band_out_rows = 1 + (band_rows - p.kernel_h) / p.stride_h;
  p.direct = true;
}

// Splits the work over the caller's threads and runs it.
template <class Isa, typename Out>
void RunConv(ConvProblem& p, const Workspace& workspace) {
  WorkerPool* const workers = workspace.workers;
  p.workspace = &workspace;
  p.pixels = int64_t{p.out_h} * p.out_w;
  p.channel_tiles = (p.layout.blocks + Isa::kTileBlocks - 1) / Isa::kTileBlocks;
  p.chunks = (p.layout.depth + kPanelDepth - 1) / kPanelDepth;
  ChooseDirect<Isa>(p);
  p.pointwise = p.kernel_h == 1 && p.kernel_w == 1 && p.stride_h == 1 && p.stride_w == 1 && p.pad_top == 0 &&
                p.pad_left == 0 && p.dense_input && p.chunks == 1 && p.in_h == p.out_h && p.in_w == p.out_w;
  if (p.direct) {
    p.row_tiles = (p.out_w + Isa::kTilePixels - 1) / Isa::kTilePixels;
    p.pixel_tiles = p.out_h * p.row_tiles;
  } else {
    p.pixel_tiles = (p.pixels + Isa::kTilePixels - 1) / Isa::kTilePixels;
  }
  ClampBounds(*p.requant, &p.clamp_low, &p.clamp_high);
  const int32_t threads = ThreadCount(workers, p.pixels * p.out_c * p.layout.depth);
  const int64_t wanted = int64_t{threads} * kTasksPerThread;
  // Pixel tiles first (each task fills its panels once); channel tiles when there are few pixels.
  p.pixel_parts = static_cast<int32_t>(p.pixel_tiles < wanted ? p.pixel_tiles : wanted);
  int64_t channel_parts = (wanted + p.pixel_parts - 1) / p.pixel_parts;
  if (channel_parts > p.channel_tiles) channel_parts = p.channel_tiles;
  if (threads == 1) p.pixel_parts = 1, channel_parts = 1;
  const int64_t fewest_channel_parts = (p.channel_tiles + kMaxTaskChannelTiles - 1) / kMaxTaskChannelTiles;
  p.channel_parts = static_cast<int32_t>(channel_parts > fewest_channel_parts ? channel_parts : fewest_channel_parts);
  RunTasks(workers, p.pixel_parts * p.channel_parts, p.direct ? &DirectConvTask<Isa, Out> : &PanelConvTask<Isa, Out>,
           &p);
}

template <class Isa>
void Conv2D(const Conv2DParams& params, const ConstInt8View& input, const ConvFilter& filter, const Int8View& output) {
  ConvProblem p;
  const WeightShape shape{filter.out_channels, filter.kernel_h, filter.kernel_w, filter.in_channels};
  if (filter.packed == nullptr || !PackedLayoutOf(shape, &p.layout)) {
    reference::Conv2D(params, input, filter, output);
    return;
  }
  p.input = input.data;
  p.in_h = input.height;
  p.in_w = input.width;
  p.in_c = input.channels;
  p.in_pixel_stride = input.pixel_stride;
  p.dense_input = input.pixel_stride == input.channels;
  p.kernel_h = filter.kernel_h;
  p.kernel_w = filter.kernel_w;
  p.stride_h = params.stride_h;
  p.stride_w = params.stride_w;
  p.pad_top = params.pad_top;
  p.pad_left = params.pad_left;
  p.input_zero_point = params.input_zero_point;
  p.row_values = int64_t{filter.kernel_w} * filter.in_channels;
  p.weights = reinterpret_cast<const int8_t*>(filter.packed);
  p.sums = reinterpret_cast<const int32_t*>(filter.packed + p.layout.sums_offset);
  p.bias = filter.bias;
  p.out_c = filter.out_channels;
  p.output = output.data;
  p.out_h = output.height;
  p.out_w = output.width;
  p.out_pixel_stride = output.pixel_stride;
  p.requant = &params.requant;
  RunConv<Isa, int8_t>(p, params.workspace);
}

// out[o] = requant(bias[o] + sum_k (input[k] - input_zero_point) * w[o][k]) for the
// output_size x input_size matrix w packed at `packed` (bias may be nullptr: zeros), as the
// 1 x 1 convolution of a 1 x 1 x K input.
template <class Isa, typename Out>
void MatrixVector(const int8_t* input, int32_t input_size, int32_t input_zero_point, const uint8_t* packed,
                  const PackedLayout& layout, const int32_t* bias, int32_t output_size, const Requantization& requant,
                  Out* output, const Workspace& workspace) {
  ConvProblem p;
  p.layout = layout;
  p.input = input;
  p.in_h = p.in_w = 1;
  p.in_c = input_size;
  p.in_pixel_stride = input_size;
  p.dense_input = true;
  p.kernel_h = p.kernel_w = 1;
  p.stride_h = p.stride_w = 1;
  p.input_zero_point = input_zero_point;
  p.row_values = input_size;
  p.weights = reinterpret_cast<const int8_t*>(packed);
  p.sums = reinterpret_cast<const int32_t*>(packed + layout.sums_offset);
  p.bias = bias;
  p.out_c = output_size;
  p.output = output;
  p.out_h = p.out_w = 1;
  p.out_pixel_stride = output_size;
  p.requant = &requant;
  RunConv<Isa, Out>(p, workspace);
}

template <class Isa, typename Out>
void FullyConnected(const FullyConnectedParams& params, const int8_t* input, const int8_t* weights, const int32_t* bias,
                    Out* output,
                    void (*reference)(const FullyConnectedParams&, const int8_t*, const int8_t*, const int32_t*,
                                      Out*)) {
  PackedLayout layout;
  if (params.packed_weights == nullptr ||
      !PackedLayoutOf(WeightShape{params.output_size, 1, 1, params.input_size}, &layout)) {
    reference(params, input, weights, bias, output);
    return;
  }
  MatrixVector<Isa>(input, params.input_size, params.input_zero_point, params.packed_weights, layout, bias,
                    params.output_size, params.requant, output, params.workspace);
}

}  // namespace
}  // namespace kestrel::kernels::optimized

#endif  // KESTREL_KERNELS_OPTIMIZED_CONV_DRIVER_H_
