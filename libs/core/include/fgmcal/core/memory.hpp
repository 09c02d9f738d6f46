// Large arrays backed by transparent huge pages.
//
// A day of 1 Hz telemetry fills tens of MB of freshly allocated memory; in 4 KiB
// pages each first touch is a page fault (about 5 µs each on the development
// machine's virtual CPU, a fifth of a calibrate-scalar run). Where the kernel
// offers transparent huge pages on request (`madvise` mode, Debian's default),
// advising the 2 MiB-aligned interior of such an array makes it fault in
// 2 MiB at a time. Nothing changes where the kernel has THP off or always on.
//
// The hint costs up to 2 MiB of resident memory per array (a huge page is
// whole once touched), so it is a process-wide choice: the batch tools make
// it (set_prefer_huge_pages), the services, whose memory is bounded by a
// day, do not.
#pragma once

#include <cstddef>
#include <vector>

namespace fgmcal::memory {

/// Smallest block worth advising (below it the rounding to 2 MiB leaves nothing).
inline constexpr std::size_t kHugeAdviseMin = std::size_t{4} << 20;

/// Advises the kernel to back the 2 MiB-aligned pages inside [p, p + bytes) with huge
/// pages (MADV_HUGEPAGE). Blocks under kHugeAdviseMin and failures are ignored: it is a hint.
void advise_huge_pages(const void* p, std::size_t bytes);

/// Whether reserve() advises huge pages in this process (default: no).
void set_prefer_huge_pages(bool on);
[[nodiscard]] bool prefer_huge_pages();

/// v.reserve(n), then (where the process prefers them) the hint on the reserved storage.
template <class T, class A>
void reserve(std::vector<T, A>& v, std::size_t n) {
  v.reserve(n);
  if (prefer_huge_pages()) advise_huge_pages(v.data(), v.capacity() * sizeof(T));
}

}  // namespace fgmcal::memory
