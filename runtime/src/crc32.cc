#include "kestrel/crc32.h"

namespace kestrel {
namespace {

constexpr uint32_t kPolynomial = 0xEDB88320u;  // 0x04C11DB7 bit-reversed

// table[b] is the CRC register after shifting the byte b through it (eight polynomial steps).
struct Crc32Table {
  uint32_t entry[256];
  constexpr Crc32Table() : entry() {
    for (uint32_t b = 0; b < 256; ++b) {
      uint32_t r = b;
      for (int bit = 0; bit < 8; ++bit) r = (r & 1u) ? (r >> 1) ^ kPolynomial : r >> 1;
      entry[b] = r;
    }
  }
};
constexpr Crc32Table kTable;

}  // namespace

uint32_t Crc32(const uint8_t* data, size_t size, uint32_t crc) {
  uint32_t r = ~crc;
  for (size_t i = 0; i < size; ++i) r = kTable.entry[(r ^ data[i]) & 0xFFu] ^ (r >> 8);
  return ~r;
}

}  // namespace kestrel
