// Large arrays backed by transparent huge pages.
//
// A day of 1 Hz telemetry fills tens of MB of freshly allocated memory; in 4 KiB
// pages each first touch is a page fault (about 5 µs each on the development
// machine's virtual CPU, a fifth of a calibrate-scalar run). Where the kernel
// offers transparent huge pages on request (`madvise` mode, Debian's default),
// advising the 2 MiB-aligned interior of such an array makes it fault in
// 2 MiB at a time. Nothing changes where the kernel has THP off or always on.
#pragma once

#include <cstddef>
#include <vector>

namespace fgmcal::memory {

/// Smallest block worth advising (below it the rounding to 2 MiB leaves nothing).
inline constexpr std::size_t kHugeAdviseMin = std::size_t{4} << 20;

/// Advises the kernel to back the 2 MiB-aligned pages inside [p, p + bytes) with huge
/// pages (MADV_HUGEPAGE). Blocks under kHugeAdviseMin and failures are ignored: it is a hint.
void advise_huge_pages(const void* p, std::size_t bytes);

/// v.reserve(n), then the hint on the reserved storage.
template <class T, class A>
void reserve_huge(std::vector<T, A>& v, std::size_t n) {
  v.reserve(n);
  advise_huge_pages(v.data(), v.capacity() * sizeof(T));
}

}  // namespace fgmcal::memory
