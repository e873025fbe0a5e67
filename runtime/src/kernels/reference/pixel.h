// Addressing inside an ActivationView (kernel_types.h), shared by the reference kernels.
#ifndef KESTREL_KERNELS_REFERENCE_PIXEL_H_
#define KESTREL_KERNELS_REFERENCE_PIXEL_H_

#include <cstddef>
#include <cstdint>

#include "kestrel/kernels/kernel_types.h"

namespace kestrel::kernels::reference {

// The first channel of pixel (y, x): element (y * width + x) * pixel_stride, formed in
// ptrdiff_t so that large tensors do not overflow int32.
template <typename T>
T* PixelAt(const ActivationView<T>& view, int32_t y, int32_t x) {
  return view.data + (ptrdiff_t{y} * view.width + x) * view.pixel_stride;
}

}  // namespace kestrel::kernels::reference

#endif  // KESTREL_KERNELS_REFERENCE_PIXEL_H_
