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

}  // namespace
}  // namespace kestrel
