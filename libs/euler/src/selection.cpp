// The quiet-time selection: presets and the per-sample criterion flags.
#include <cmath>

#include "fgmcal/euler/euler.hpp"

namespace fgmcal::euler {

const char* criterion_name(Criterion c) {
  switch (c) {
    case kKp: return "kp";
    case kDst: return "dst";
    case kDstRate: return "ddst_dt";
    case kImfBy: return "imf_by";
    case kMlt: return "mlt";
    case kIndexMissing: return "index_missing";
    case kLatitude: return "latitude";
    case kSza: return "sza";
  }
  return "?";
}

Selection Selection::preset(const std::string& name) {
  Selection s;
  if (name == "none") return s;
  if (name == "paper" || name == "night") {
    s.kp_max = 2.0;
    s.kp_strict = true;
    s.dst_abs_max_nT = 15.0;
    if (name == "night") {
      s.mlt_window_h = std::array<double, 2>{21.0, 3.0};
      s.imf_by_abs_max_nT = 3.0;
    }
    return s;
  }
  throw std::invalid_argument("unknown selection preset '" + name + "' (paper, night or none)");
}

std::map<std::string, std::size_t> apply_selection(std::vector<VectorSample>& v, const Selection& sel) {
  std::map<std::string, std::size_t> counts;
  for (Criterion c : {kKp, kDst, kDstRate, kImfBy, kMlt, kIndexMissing, kLatitude, kSza}) counts[criterion_name(c)] = 0;
  auto in_window = [](double x, const std::array<double, 2>& w) {
    return w[0] <= w[1] ? (x >= w[0] && x < w[1]) : (x >= w[0] || x < w[1]);
  };
  for (auto& s : v) {
    std::uint32_t f = 0;
    bool missing = false;
    auto check = [&](double value, bool bad, Criterion c) {
      if (!std::isfinite(value)) {
        missing = true;
      } else if (bad) {
        f |= c;
      }
    };
    if (sel.kp_max) check(s.kp, sel.kp_strict ? !(s.kp < *sel.kp_max) : !(s.kp <= *sel.kp_max), kKp);
    if (sel.dst_abs_max_nT) check(s.dst, sel.dst_inclusive ? !(std::abs(s.dst) <= *sel.dst_abs_max_nT) : !(std::abs(s.dst) < *sel.dst_abs_max_nT), kDst);
    if (sel.ddst_dt_abs_max_nT_per_h) check(s.ddst_dt, !(std::abs(s.ddst_dt) < *sel.ddst_dt_abs_max_nT_per_h), kDstRate);
    if (sel.imf_by_abs_max_nT) check(s.imf_by, !(std::abs(s.imf_by) < *sel.imf_by_abs_max_nT), kImfBy);
    if (sel.mlt_window_h && !in_window(s.mlt_h, *sel.mlt_window_h)) f |= kMlt;
    if (sel.abs_mlat_max_deg && std::abs(s.mlat_deg) > *sel.abs_mlat_max_deg) f |= kLatitude;
    if (sel.sza_min_deg && s.sza_deg < *sel.sza_min_deg) f |= kSza;
    if (missing) f |= kIndexMissing;
    s.flags = f;
    for (Criterion c : {kKp, kDst, kDstRate, kImfBy, kMlt, kIndexMissing, kLatitude, kSza}) {
      if (f & c) ++counts[criterion_name(c)];
    }
  }
  return counts;
}

}  // namespace fgmcal::euler
