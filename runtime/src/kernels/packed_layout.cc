// BLOCKED_16X4 packing and its check (kestrel/kernels/packed_layout.h).
#include "kestrel/kernels/packed_layout.h"

#include <cinttypes>
#include <cstdint>

namespace kestrel::kernels {
namespace {

int64_t RoundUp(int64_t x, int64_t multiple) { return (x + multiple - 1) / multiple * multiple; }

// Calls visit(packed_offset, value) for every weight byte of the layout in increasing offset
// order, with the value PackWeights stores there. Stops early when visit returns false.
template <typename Visit>
bool VisitWeightBytes(const int8_t* canonical, const WeightShape& shape, const PackedLayout& layout, Visit&& visit) {
  const int64_t row_values = int64_t{shape.kernel_w} * shape.in_channels;  // KW * I
  const int64_t channel_values = row_values * shape.kernel_h;              // KH * KW * I
  int64_t offset = 0;
  for (int64_t block = 0; block < layout.blocks; ++block) {
    for (int64_t group = 0; group < layout.block_groups; ++group) {
      // Where depth index k = 4 group + j sits inside one channel's OHWI values, or -1 for padding.
      int64_t source[kPackedGroupDepth];
      const int64_t k = group * kPackedGroupDepth;
      int64_t row = k / layout.row_depth;
      int64_t r = k - row * layout.row_depth;
      for (int32_t j = 0; j < kPackedGroupDepth; ++j, ++r) {
        if (r == layout.row_depth) {
          r = 0;
          ++row;
        }
        source[j] = group < layout.groups && r < row_values ? row * row_values + r : -1;
      }
      for (int32_t lane = 0; lane < kPackedBlockChannels; ++lane) {
        const int64_t channel = block * kPackedBlockChannels + lane;
        for (int32_t j = 0; j < kPackedGroupDepth; ++j, ++offset) {
          const bool real = channel < shape.out_channels && source[j] >= 0;
          const int8_t value = real ? canonical[channel * channel_values + source[j]] : 0;
          if (!visit(offset, static_cast<uint8_t>(value))) return false;
        }
      }
    }
  }
  return true;
}

// sum over all values of output channel `channel` (0 past O). |sum| <= 127 * KH * KW * I, which
// the verifier's accumulator bound keeps below 2^31.
int32_t ChannelSum(const int8_t* canonical, const WeightShape& shape, int64_t channel) {
  if (channel >= shape.out_channels) return 0;
  const int64_t n = int64_t{shape.kernel_h} * shape.kernel_w * shape.in_channels;
  int64_t sum = 0;
  for (int64_t i = 0; i < n; ++i) sum += canonical[channel * n + i];
  return static_cast<int32_t>(sum);
}

void StoreLittleEndian(int32_t value, uint8_t* out) {
  const uint32_t bits = static_cast<uint32_t>(value);
  for (int i = 0; i < 4; ++i) out[i] = static_cast<uint8_t>(bits >> (8 * i));
}

int32_t LoadLittleEndian(const uint8_t* in) {
  uint32_t bits = 0;
  for (int i = 0; i < 4; ++i) bits |= uint32_t{in[i]} << (8 * i);
  return static_cast<int32_t>(bits);
}

}  // namespace

bool PackedLayoutOf(const WeightShape& shape, PackedLayout* layout) {
  if (shape.out_channels < 1 || shape.kernel_h < 1 || shape.kernel_w < 1 || shape.in_channels < 1) return false;
  PackedLayout l;
  l.row_depth = RoundUp(int64_t{shape.kernel_w} * shape.in_channels, kPackedGroupDepth);
  l.depth = l.row_depth * shape.kernel_h;
  l.groups = l.depth / kPackedGroupDepth;
  l.block_groups = RoundUp(l.groups, kPackedBlockGroupMultiple);
  l.blocks = RoundUp(shape.out_channels, kPackedBlockChannels) / kPackedBlockChannels;
  // Every factor is < 2^31 and the products are checked against 2^30 one at a time.
  if (l.depth > kMaxPackedBytes || l.block_groups * kPackedGroupBytes > kMaxPackedBytes) return false;
  l.block_bytes = l.block_groups * kPackedGroupBytes;
  if (l.blocks > kMaxPackedBytes / (l.block_bytes + kPackedGroupBytes)) return false;
  l.sums_offset = l.blocks * l.block_bytes;
  l.total_bytes = l.sums_offset + l.blocks * kPackedBlockChannels * int64_t{sizeof(int32_t)};
  *layout = l;
  return true;
}

void PackWeights(const int8_t* canonical, const WeightShape& shape, uint8_t* packed) {
  PackedLayout layout;
  if (!PackedLayoutOf(shape, &layout)) return;
  VisitWeightBytes(canonical, shape, layout, [packed](int64_t offset, uint8_t value) {
    packed[offset] = value;
    return true;
  });
  for (int64_t channel = 0; channel < layout.blocks * kPackedBlockChannels; ++channel) {
    StoreLittleEndian(ChannelSum(canonical, shape, channel), packed + layout.sums_offset + 4 * channel);
  }
}

Status CheckPackedWeights(const int8_t* canonical, const WeightShape& shape, const uint8_t* packed,
                          size_t packed_size) {
  PackedLayout layout;
  if (!PackedLayoutOf(shape, &layout)) {
    return Status::Error(
        StatusCode::kInvalidModel,
        "weights %" PRId32 "x%" PRId32 "x%" PRId32 "x%" PRId32 " cannot be packed (empty or over %lld bytes)",
        shape.out_channels, shape.kernel_h, shape.kernel_w, shape.in_channels, static_cast<long long>(kMaxPackedBytes));
  }
  if (static_cast<uint64_t>(layout.total_bytes) != packed_size) {
    return Status::Error(StatusCode::kInvalidModel,
                         "packed weights hold %llu bytes; BLOCKED_16X4 of %" PRId32 "x%" PRId32 "x%" PRId32 "x%" PRId32
                         " needs %lld",
                         static_cast<unsigned long long>(packed_size), shape.out_channels, shape.kernel_h,
                         shape.kernel_w, shape.in_channels, static_cast<long long>(layout.total_bytes));
  }
  int64_t bad_offset = -1;
  uint8_t expected = 0;
  VisitWeightBytes(canonical, shape, layout, [&](int64_t offset, uint8_t value) {
    if (packed[offset] == value) return true;
    bad_offset = offset;
    expected = value;
    return false;
  });
  if (bad_offset >= 0) {
    const int64_t group_index = bad_offset / kPackedGroupBytes;
    const int64_t lane = bad_offset % kPackedGroupBytes / kPackedGroupDepth;
    return Status::Error(
        StatusCode::kInvalidModel,
        "packed weight byte %lld (channel %lld, depth %lld) is %d, the canonical weights give %d",
        static_cast<long long>(bad_offset),
        static_cast<long long>(group_index / layout.block_groups * kPackedBlockChannels + lane),
        static_cast<long long>(group_index % layout.block_groups * kPackedGroupDepth + bad_offset % kPackedGroupDepth),
        static_cast<int8_t>(packed[bad_offset]), static_cast<int8_t>(expected));
  }
  for (int64_t channel = 0; channel < layout.blocks * kPackedBlockChannels; ++channel) {
    const int32_t stored = LoadLittleEndian(packed + layout.sums_offset + 4 * channel);
    const int32_t sum = ChannelSum(canonical, shape, channel);
    if (stored != sum) {
      return Status::Error(StatusCode::kInvalidModel,
                           "packed channel sum %lld is %" PRId32 ", the canonical weights give %" PRId32,
                           static_cast<long long>(channel), stored, sum);
    }
  }
  return Status::Ok();
}

}  // namespace kestrel::kernels
