// BLOCKED_16X4: the weight layout of the optimised convolution and fully connected kernels
// (schema: Tensor.packing = BLOCKED_16X4, Tensor.packed_buffer). The host packs each conv or FC
// weight tensor once with PackWeights and stores the result in the model file next to the
// canonical OHWI copy; the verifier checks with CheckPackedWeights that the stored bytes are
// exactly what PackWeights gives, and the kernels read them in place.
//
// The layout is what a dot-product instruction wants: 4 consecutive depth values of 16 output
// channels side by side (AVX-512 vpdpbusd reads one 64-byte group of a block, AVX2 half of it,
// NEON sdot a quarter). For a filter OHWI [O][KH][KW][I]:
//   R  = round_up(KW * I, 4)   one kernel row: the KW * I values (kx, i) in OHWI order, zero-padded
//   Kp = KH * R                the depth: kernel rows one after the other
//   G  = Kp / 4                groups of 4 depth values;   G4 = round_up(G, 4) (zero groups after G)
//   OB = ceil(O / 16)          blocks of 16 output channels (channels past O are zero)
// Byte ((b * G4 + g) * 16 + lane) * 4 + j, for depth index k = 4 g + j, row ky = k / R and
// r = k % R, holds filter[16 b + lane][ky][r / I][r % I] when 16 b + lane < O, g < G and
// r < KW * I, and 0 otherwise. After the OB * G4 * 64 weight bytes follow OB * 16 little-endian
// int32 channel sums: sum[o] = sum of all filter[o] values (0 past O); the kernels fold the input
// zero point in with them. A fully connected [O, K] matrix packs as the filter O x 1 x 1 x K.
//
// Packing the (kx, i) run of a kernel row as a whole (instead of padding every tap to 4) costs
// nothing when I is a multiple of 4 (the two are the same bytes) and keeps the 3-channel stem
// at 21 -> 24 values per row instead of 28.
#ifndef KESTREL_KERNELS_PACKED_LAYOUT_H_
#define KESTREL_KERNELS_PACKED_LAYOUT_H_

#include <cstddef>
#include <cstdint>

#include "kestrel/status.h"

namespace kestrel::kernels {

constexpr int32_t kPackedBlockChannels = 16;
constexpr int32_t kPackedGroupDepth = 4;
constexpr int32_t kPackedBlockGroupMultiple = 4;
constexpr int32_t kPackedGroupBytes = kPackedBlockChannels * kPackedGroupDepth;  // 64

// A filter's shape, OHWI; a fully connected [O, K] matrix is {O, 1, 1, K}.
struct WeightShape {
  int32_t out_channels = 0;
  int32_t kernel_h = 0;
  int32_t kernel_w = 0;
  int32_t in_channels = 0;
};

struct PackedLayout {
  int64_t row_depth = 0;     // R
  int64_t depth = 0;         // Kp
  int64_t groups = 0;        // G
  int64_t block_groups = 0;  // G4
  int64_t blocks = 0;        // OB
  int64_t block_bytes = 0;   // G4 * 64: from one block to the next
  int64_t sums_offset = 0;   // OB * block_bytes
  int64_t total_bytes = 0;   // sums_offset + OB * 64
};

// Largest packed tensor accepted (keeps every offset inside int64 and ptrdiff_t on 32-bit targets).
constexpr int64_t kMaxPackedBytes = int64_t{1} << 30;

// The layout of `shape`; false when a size is < 1 or the packed bytes would exceed kMaxPackedBytes.
bool PackedLayoutOf(const WeightShape& shape, PackedLayout* layout);

// Writes layout.total_bytes bytes (PackedLayoutOf(shape)) to `packed`; `canonical` holds the
// O * KH * KW * I OHWI values.
void PackWeights(const int8_t* canonical, const WeightShape& shape, uint8_t* packed);

// Ok when the `packed_size` bytes at `packed` are exactly PackWeights(canonical, shape); otherwise
// an kInvalidModel error that names the first differing byte. Allocates nothing.
Status CheckPackedWeights(const int8_t* canonical, const WeightShape& shape, const uint8_t* packed, size_t packed_size);

}  // namespace kestrel::kernels

#endif  // KESTREL_KERNELS_PACKED_LAYOUT_H_
