#pragma once
// Frame-sized buffers backed by transparent huge pages where the kernel offers them on request
// (THP "madvise" mode, the Debian default): a 1920 x 1200 frame's ~60 MB of fresh buffers
// otherwise cost ~15 000 page faults per process. Only advice: the bytes are the same either
// way.
#include <sys/mman.h>

#include <cstddef>
#include <cstdint>
#include <vector>

namespace tangle::sensor_internal {

// Sizes `v` to n elements, asking for huge pages on a fresh allocation before its first touch
// (reserve, advise, then resize, which value-initializes).
template <typename T>
void ResizeOnHugePages(std::vector<T>* v, std::size_t n) {
#ifdef MADV_HUGEPAGE
  if (v->capacity() < n) {
    v->reserve(n);
    constexpr std::uintptr_t kHuge = std::uintptr_t{1} << 21;  // 2 MiB, x86-64
    const auto begin = reinterpret_cast<std::uintptr_t>(v->data());
    const std::uintptr_t first = (begin + kHuge - 1) & ~(kHuge - 1);
    const std::uintptr_t last = (begin + n * sizeof(T)) & ~(kHuge - 1);
    if (last > first) madvise(reinterpret_cast<void*>(first), last - first, MADV_HUGEPAGE);
  }
#endif
  v->resize(n);
}

}  // namespace tangle::sensor_internal
