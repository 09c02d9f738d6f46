// Why a spline fit is not usable: the reasons both fits (fit.cpp from the items,
// linearized.cpp from bins) give, in one place.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "fgmcal/dataset/dataset.hpp"
#include "fgmcal/spline/bspline.hpp"

namespace fgmcal::spline::detail {

/// The first knot interval holding fewer than `minimum` items, as a reason; empty when none does.
inline std::string sparse_interval(const UniformCubic& grid, const std::vector<std::size_t>& per_interval,
                                   std::size_t minimum) {
  for (std::size_t i = 0; i < per_interval.size(); ++i) {
    if (per_interval[i] >= minimum) continue;
    const int k = static_cast<int>(i);
    return "knot interval " + std::to_string(k) + " (from " + dataset::utc_date(grid.knot(k)) + ") holds " +
           std::to_string(per_interval[i]) + " items: too few to determine its coefficients (choose a larger knot spacing)";
  }
  return {};
}

inline std::string ill_conditioned(double condition) {
  return "ill-conditioned (condition " + std::to_string(condition) +
         "): the data do not determine every coefficient (a period much shorter than the knot spacing, "
         "or poor coverage of field directions)";
}

}  // namespace fgmcal::spline::detail
