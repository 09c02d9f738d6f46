// FGM–CDSM pairs: the pre-flight correction of the FGM samples and the CDSM
// magnitude interpolated to each FGM tag (see pairing.hpp).
#include "fgmcal/calib/pairing.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "fgmcal/core/memory.hpp"

namespace fgmcal::calib {

std::vector<ScalarPair> pair_scalar(const dataset::Dataset& d, const auxdata::Preflight& pre, double t_from,
                                    double t_to, bool need_hk, const PairingOptions& opt, PairingStats& st) {
  PairingOptions o = opt;
  if (o.max_gap_s <= 0.0) o.max_gap_s = 1.5 * dataset::cadence(d.cdsm);
  if (o.hk_max_age_s <= 0.0) o.hk_max_age_s = 1.5 * dataset::cadence(d.hk);
  std::vector<ScalarPair> out;
  const auto& c = d.cdsm;
  const auto& hk = d.hk;
  std::size_t k = dataset::lower_index(c, t_from - 10.0);
  std::size_t h = dataset::lower_index(hk, t_from - 10.0);
  const std::size_t first = dataset::lower_index(d.fgm, t_from);
  memory::reserve(out, dataset::lower_index(d.fgm, t_to) - first);  // at most one pair per FGM sample: no regrowth
  for (std::size_t i = first; i < d.fgm.size() && d.fgm[i].t < t_to; ++i) {
    const dataset::FgmSample& f = d.fgm[i];
    ++st.fgm;
    // k: the last CDSM sample at or before the FGM tag.
    while (k + 1 < c.size() && c[k + 1].t <= f.t + 1e-6) ++k;
    if (c.empty() || c[k].t > f.t + 1e-6) {
      ++st.unpaired;
      continue;
    }
    ScalarPair p;
    p.t = f.t;
    const bool prev = k > 0 && c[k].t - c[k - 1].t <= o.max_gap_s;
    const bool next = k + 1 < c.size() && c[k + 1].t - c[k].t <= o.max_gap_s;
    if (std::abs(c[k].t - f.t) < 1e-6) {  // same time tag
      p.b_cdsm_nT = c[k].f_nT;
      if (prev && next) {
        p.db_cdsm_dt = (c[k + 1].f_nT - c[k - 1].f_nT) / (c[k + 1].t - c[k - 1].t);
      } else if (next) {
        p.db_cdsm_dt = (c[k + 1].f_nT - c[k].f_nT) / (c[k + 1].t - c[k].t);
      } else if (prev) {
        p.db_cdsm_dt = (c[k].f_nT - c[k - 1].f_nT) / (c[k].t - c[k - 1].t);
      } else {
        ++st.unpaired;
        continue;
      }
    } else if (next) {  // between two CDSM samples close enough to interpolate
      const double gap = c[k + 1].t - c[k].t;
      const double w = (f.t - c[k].t) / gap;
      p.b_cdsm_nT = c[k].f_nT + w * (c[k + 1].f_nT - c[k].f_nT);
      p.db_cdsm_dt = (c[k + 1].f_nT - c[k].f_nT) / gap;
    } else {
      ++st.unpaired;
      continue;
    }
    while (h + 1 < hk.size() && hk[h + 1].t <= f.t + 1e-6) ++h;
    const bool hk_ok = !hk.empty() && hk[h].t <= f.t + 1e-6 && f.t - hk[h].t <= o.hk_max_age_s;
    if (hk_ok) {
      p.hk = hk[h].values;
    } else if (need_hk) {
      ++st.unpaired;
      continue;
    }  // else: zeros, unused by a model without the coupling term
    p.f_nT = pre.apply(f.f_raw_nT, f.t_sensor_degC, f.t_electronics_degC);
    p.t_sensor_degC = f.t_sensor_degC;
    p.t_electronics_degC = f.t_electronics_degC;
    p.dt_sensor_degC = f.t_sensor_degC - pre.reference_temperature_sensor_degC;
    out.push_back(p);
    ++st.paired;
  }
  return out;
}

}  // namespace fgmcal::calib
