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

std::uint32_t selection_flags(const Selection& sel, double kp, double dst, double ddst_dt, double imf_by, double mlt_h,
                              double mlat_deg, double sza_deg) {
  auto in_window = [](double x, const std::array<double, 2>& w) {
    return w[0] <= w[1] ? (x >= w[0] && x < w[1]) : (x >= w[0] || x < w[1]);
  };
  std::uint32_t f = 0;
  bool missing = false;
  auto check = [&](double value, bool bad, Criterion c) {
    if (!std::isfinite(value)) {
      missing = true;
    } else if (bad) {
      f |= c;
    }
  };
  if (sel.kp_max) check(kp, sel.kp_strict ? !(kp < *sel.kp_max) : !(kp <= *sel.kp_max), kKp);
  if (sel.dst_abs_max_nT)
    check(dst, sel.dst_inclusive ? !(std::abs(dst) <= *sel.dst_abs_max_nT) : !(std::abs(dst) < *sel.dst_abs_max_nT), kDst);
  if (sel.ddst_dt_abs_max_nT_per_h) check(ddst_dt, !(std::abs(ddst_dt) < *sel.ddst_dt_abs_max_nT_per_h), kDstRate);
  if (sel.imf_by_abs_max_nT) check(imf_by, !(std::abs(imf_by) < *sel.imf_by_abs_max_nT), kImfBy);
  if (sel.mlt_window_h && !in_window(mlt_h, *sel.mlt_window_h)) f |= kMlt;
  if (sel.abs_mlat_max_deg && std::abs(mlat_deg) > *sel.abs_mlat_max_deg) f |= kLatitude;
  if (sel.sza_min_deg && sza_deg < *sel.sza_min_deg) f |= kSza;
  if (missing) f |= kIndexMissing;
  return f;
}

std::map<std::string, std::size_t> apply_selection(std::vector<VectorSample>& v, const Selection& sel) {
  std::map<std::string, std::size_t> counts;
  for (Criterion c : {kKp, kDst, kDstRate, kImfBy, kMlt, kIndexMissing, kLatitude, kSza}) counts[criterion_name(c)] = 0;
  for (auto& s : v) {
    s.flags = selection_flags(sel, s.kp, s.dst, s.ddst_dt, s.imf_by, s.mlt_h, s.mlat_deg, s.sza_deg);
    for (Criterion c : {kKp, kDst, kDstRate, kImfBy, kMlt, kIndexMissing, kLatitude, kSza}) {
      if (s.flags & c) ++counts[criterion_name(c)];
    }
  }
  return counts;
}

}  // namespace fgmcal::euler
