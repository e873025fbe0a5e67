// CRC-32 (IEEE 802.3): the standard check values and chaining.
#include "kestrel/crc32.h"

#include <gtest/gtest.h>

#include <cstring>
#include <vector>

namespace kestrel {
namespace {

uint32_t Crc(const char* text) { return Crc32(reinterpret_cast<const uint8_t*>(text), std::strlen(text)); }

TEST(Crc32, KnownValues) {
  EXPECT_EQ(Crc(""), 0x00000000u);
  EXPECT_EQ(Crc("123456789"), 0xCBF43926u);  // the catalogue's check value for CRC-32/ISO-HDLC
  EXPECT_EQ(Crc("The quick brown fox jumps over the lazy dog"), 0x414FA339u);
  const std::vector<uint8_t> zeros(32, 0);
  EXPECT_EQ(Crc32(zeros.data(), zeros.size()), 0x190A55ADu);
}

TEST(Crc32, ChainsAcrossPieces) {
  const char* text = "The quick brown fox jumps over the lazy dog";
  const auto* bytes = reinterpret_cast<const uint8_t*>(text);
  const size_t size = std::strlen(text);
  for (size_t split = 0; split <= size; ++split) {
    EXPECT_EQ(Crc32(bytes + split, size - split, Crc32(bytes, split)), 0x414FA339u) << "split at " << split;
  }
}

// The sliced loop against the definition, one bit at a time, at every length and alignment
// around its 8-byte steps.
TEST(Crc32, EqualsTheBitwiseDefinition) {
  std::vector<uint8_t> bytes(300);
  uint32_t state = 12345;
  for (uint8_t& b : bytes) b = static_cast<uint8_t>((state = state * 1103515245u + 12345u) >> 24);
  for (size_t offset = 0; offset < 9; ++offset) {
    for (size_t size = 0; offset + size <= bytes.size(); size += 7) {
      uint32_t r = 0xFFFFFFFFu;
      for (size_t i = 0; i < size; ++i) {
        r ^= bytes[offset + i];
        for (int bit = 0; bit < 8; ++bit) r = (r & 1u) ? (r >> 1) ^ 0xEDB88320u : r >> 1;
      }
      EXPECT_EQ(Crc32(bytes.data() + offset, size), ~r) << "offset " << offset << ", size " << size;
    }
  }
}

}  // namespace
}  // namespace kestrel
