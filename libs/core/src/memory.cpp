// Transparent huge page hints for large arrays (see memory.hpp).
#include "fgmcal/core/memory.hpp"

#include <sys/mman.h>

#include <atomic>
#include <cstdint>

namespace fgmcal::memory {
namespace {
std::atomic<bool> g_prefer_huge{false};
}  // namespace

void set_prefer_huge_pages(bool on) { g_prefer_huge.store(on, std::memory_order_relaxed); }
bool prefer_huge_pages() { return g_prefer_huge.load(std::memory_order_relaxed); }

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
