// Counts heap allocations: heap_counter.cc replaces malloc, calloc, realloc, the aligned
// allocators and operator new/delete of the executable it is linked into (forwarding to glibc's
// __libc_* entry points), and counts every allocation made while counting is on. Under
// AddressSanitizer, which owns the allocator, it counts through the sanitizer's malloc hook.
#ifndef KESTREL_FIRMWARE_SIM_HEAP_COUNTER_H_
#define KESTREL_FIRMWARE_SIM_HEAP_COUNTER_H_

#include <cstdint>

namespace kestrel::fwsim {

void StartCountingAllocations();
void StopCountingAllocations();
// Allocations (malloc, calloc, realloc, aligned allocations, operator new) since the last start.
int64_t CountedAllocations();

}  // namespace kestrel::fwsim

#endif  // KESTREL_FIRMWARE_SIM_HEAP_COUNTER_H_
