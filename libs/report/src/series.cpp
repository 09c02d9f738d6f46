// Parameter series, trends and periodograms from the database (see series.hpp).
#include "fgmcal/report/series.hpp"

#include <algorithm>
#include <stdexcept>

#include "fgmcal/calib/daily.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/euler/run.hpp"

namespace fgmcal::report {

const std::vector<std::string>& parameter_names() {
  static const std::vector<std::string> names{"b1", "b2", "b3", "S1", "S2", "S3", "u1", "u2", "u3", "alpha", "beta", "gamma"};
  return names;
}

namespace {
// The scalar group ('b', 'S', 'u') and axis of a name, or group 0.
std::pair<char, int> scalar_index(const std::string& p) {
  if (p.size() != 2 || (p[0] != 'b' && p[0] != 'S' && p[0] != 'u') || p[1] < '1' || p[1] > '3') return {0, -1};
  return {p[0], p[1] - '1'};
}
int euler_index(const std::string& p) { return p == "alpha" ? 0 : p == "beta" ? 1 : p == "gamma" ? 2 : -1; }
}  // namespace

std::string unit_of(const std::string& param) {
  const auto [g, k] = scalar_index(param);
  if (g == 'b') return "nT";
  if (g == 'S') return "";
  if (g == 'u' || euler_index(param) >= 0) return "deg";
  throw std::invalid_argument("unknown parameter '" + param + "': S1..S3, b1..b3, u1..u3, alpha, beta or gamma");
}

Series parameter_series(store::Store& st, const std::string& param, const std::string& from, const std::string& to,
                        const std::string& model) {
  (void)unit_of(param);  // validates the name
  if (model != "daily" && model != "spline") throw std::invalid_argument("model: daily or spline, not '" + model + "'");
  Series out;
  out.param = param;
  const auto [group, k] = scalar_index(param);
  if (group) {
    for (const auto& rec : model == "spline" ? st.scalar_spline_days(from, to) : st.scalar_days(from, to)) {
      const calib::DayRecord r = calib::read_day_record(rec.record);
      if (!r.usable) continue;
      const auto& p = r.parameters;
      const auto& e = r.sigma;
      out.day.push_back(time::TaiTime::parse_iso_utc(r.date).mjd2000_utc());
      out.value.push_back(group == 'S' ? p.sensitivities[k] : group == 'b' ? p.offsets_nT[k] : p.nonorthogonality_deg[k]);
      out.sigma.push_back(group == 'S' ? e.sensitivities[k] : group == 'b' ? e.offsets_nT[k] : e.nonorthogonality_deg[k]);
      out.t_sensor.push_back(r.mean_t_sensor_degC);
      out.t_electronics.push_back(r.mean_t_electronics_degC);
    }
    return out;
  }
  const int e = euler_index(param);
  // The spline: the Euler curve at the middle of each segment (the latest curve covering it).
  for (const auto& rec : model == "spline" ? st.euler_spline_segments(from, to) : st.euler_segments(from, to)) {
    const euler::SegmentSummary r = euler::read_segment_record(rec.record);
    if (!r.usable) continue;
    const double a = time::TaiTime::parse_iso_utc(r.start_utc).mjd2000_utc();
    const double b = time::TaiTime::parse_iso_utc(r.end_utc).mjd2000_utc();
    out.day.push_back(0.5 * (a + b));
    out.value.push_back(r.euler_deg[e]);
    out.sigma.push_back(r.sigma_correlated_arcsec[e] / 3600.0);  // with the along-track correlation
  }
  return out;
}

calib::Trend trend_of(const Series& s) { return calib::trend(s.day, s.value, s.t_sensor, s.t_electronics); }

euler::Periodogram periodogram_of(const Series& s) {
  if (s.day.size() < 6) {
    throw std::runtime_error(s.param + ": " + std::to_string(s.day.size()) + " usable segments, a periodogram needs 6");
  }
  return euler::series_periodogram(s.day, s.value);
}

}  // namespace fgmcal::report
