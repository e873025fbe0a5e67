#include "kestrel/crc32.h"

#include <cstring>

namespace kestrel {
namespace {

constexpr uint32_t kPolynomial = 0xEDB88320u;  // 0x04C11DB7 bit-reversed

// Slicing by 8: entry[0][b] is the CRC register after shifting the byte b through it (eight
// polynomial steps); entry[k][b] is the same byte followed by k zero bytes, so eight input
// bytes fold into the register with eight independent lookups instead of a chain of eight.
// The model CRCs run at every load and Reverify, over megabytes of weights.
struct Crc32Tables {
  uint32_t entry[8][256];
  constexpr Crc32Tables() : entry() {
    for (uint32_t b = 0; b < 256; ++b) {
      uint32_t r = b;
      for (int bit = 0; bit < 8; ++bit) r = (r & 1u) ? (r >> 1) ^ kPolynomial : r >> 1;
      entry[0][b] = r;
    }
    for (int k = 1; k < 8; ++k) {
      for (uint32_t b = 0; b < 256; ++b) entry[k][b] = (entry[k - 1][b] >> 8) ^ entry[0][entry[k - 1][b] & 0xFFu];
    }
  }
};
constexpr Crc32Tables kTables;

}  // namespace

uint32_t Crc32(const uint8_t* data, size_t size, uint32_t crc) {
  const auto& t = kTables.entry;
  uint32_t r = ~crc;
  for (; size >= 8; data += 8, size -= 8) {
    uint32_t low, high;  // little endian, as the runtime requires of its target
    std::memcpy(&low, data, 4);
    std::memcpy(&high, data + 4, 4);
    low ^= r;
    r = t[7][low & 0xFFu] ^ t[6][(low >> 8) & 0xFFu] ^ t[5][(low >> 16) & 0xFFu] ^ t[4][low >> 24] ^
        t[3][high & 0xFFu] ^ t[2][(high >> 8) & 0xFFu] ^ t[1][(high >> 16) & 0xFFu] ^ t[0][high >> 24];
  }
  for (; size > 0; ++data, --size) r = t[0][(r ^ *data) & 0xFFu] ^ (r >> 8);
  return ~r;
}

}  // namespace kestrel
