// CRC-32 as in IEEE 802.3 / zlib / PNG: reflected polynomial 0xEDB88320, initial value and final
// XOR 0xFFFFFFFF. The model file stores this checksum over its weights (Model.weights_crc32); the
// verifier recomputes it and the model writer sets it.
#ifndef KESTREL_CRC32_H_
#define KESTREL_CRC32_H_

#include <cstddef>
#include <cstdint>

namespace kestrel {

// CRC of `size` bytes at `data`, continuing from `crc`, the CRC of the bytes before them (0 for
// none): Crc32(b, n, Crc32(a, m)) equals the CRC of a followed by b.
uint32_t Crc32(const uint8_t* data, size_t size, uint32_t crc = 0);

}  // namespace kestrel

#endif  // KESTREL_CRC32_H_
