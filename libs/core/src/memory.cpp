// Transparent huge page hints for large arrays (see memory.hpp).
#include "fgmcal/core/memory.hpp"

#include <sys/mman.h>

#include <cstdint>

namespace fgmcal::memory {

void advise_huge_pages(const void* p, std::size_t bytes) {
  if (p == nullptr || bytes < kHugeAdviseMin) return;
  constexpr std::uintptr_t kHuge = std::uintptr_t{2} << 20;
  const auto begin = reinterpret_cast<std::uintptr_t>(p);
  const std::uintptr_t lo = (begin + kHuge - 1) & ~(kHuge - 1);
  const std::uintptr_t hi = (begin + bytes) & ~(kHuge - 1);
  if (hi <= lo) return;
  (void)madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);  // a hint: EINVAL where THP is absent
}

}  // namespace fgmcal::memory
