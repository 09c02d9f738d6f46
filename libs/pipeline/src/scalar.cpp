// The scalar-calibration service (see scalar.hpp).
#include "fgmcal/pipeline/scalar.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include "fgmcal/spline/scalar_spline.hpp"
#include "fgmcal/version.hpp"

namespace fgmcal::pipeline {

Scalar::Scalar(const config::Config& c, zmq::context_t* shared)
    : Service(c, "scalar", c.endpoints.scalar, {c.endpoints.ingest}, {bus::topic::day_complete, bus::topic::late_data},
              shared),
      pre_(auxdata::Preflight::read(c.paths.preflight)) {
  o_.scalar.time_shift = c.scalar.time_shift;
  o_.scalar.hk_coupling = c.scalar.hk_coupling;
  o_.scalar.temperature_terms = c.scalar.temperature_terms;
  o_.scalar.huber_k = c.scalar.huber_k;
  o_.scalar.min_pairs = c.scalar.min_pairs;
}

void Scalar::work(const bus::Message*) {
  const bool spline = cfg_.calibration.model == "spline";
  std::map<std::string, long> done;  // date → the ingest revision its result was computed from
  for (const auto& s : store_.scalar_revisions()) done[s.key] = s.source_revision;
  std::string newest;  // the last complete day of this round's list
  for (const auto& d : store_.ingest_days("", "", false)) {
    if (stop_requested()) return;
    if (!d.complete) continue;
    newest = d.date;
    // Fresh when computed from the day's current revision (data arriving meanwhile raise it).
    const auto it = done.find(d.date);
    if (it != done.end() && it->second >= d.revision) continue;
    attempt("scalar_day", d.date, [&] {
      // calib::calibrate_day, with the pairs kept for the curve.
      calib::DayResult r;
      r.day_mjd2000 = std::floor(time::TaiTime::parse_iso_utc(d.date).mjd2000_utc());
      r.date = dataset::utc_date(dataset::day_start_tai(r.day_mjd2000));
      const std::vector<calib::ScalarPair> pairs = pair_day(d.date, r.pairing);
      r.fit = calib::calibrate_scalar(pairs, o_.scalar);
      if (spline) curve_days_.insert_or_assign(d.date, curve_day(d.date, d.revision, pairs, r.pairing, r.fit.parameters));
      store_.put_scalar({d.date, calib::day_json(r, o_.scalar), kSoftware, cfg_.hash(), time::now_utc(), d.revision});
      pub_.publish(bus::ScalarDone{d.date, r.fit.usable});
      unit_done("scalar_day", d.date);
      if (r.fit.usable) {
        spdlog::info("event=scalar_done date={} usable=true rms_nT={:.4f}", d.date, r.fit.rms_nT);
      } else {
        spdlog::info("event=scalar_done date={} usable=false reason=\"{}\"", d.date, r.fit.reason);
      }
    });
    // The windows ending by this day (the days come in date order).
    if (spline && !stop_requested()) refit_curve(d.date);
  }
  // And any other stale window (a day's data changed). Days completed since this round's list
  // was read are left to the next round, which calibrates them first.
  if (spline && !newest.empty() && !stop_requested()) refit_curve(newest);
}

std::vector<calib::ScalarPair> Scalar::pair_day(const std::string& date, calib::PairingStats& stats) const {
  const double day = std::floor(time::TaiTime::parse_iso_utc(date).mjd2000_utc());
  // The day's telemetry is freed once paired.
  const auto data = dataset::load_archive({cfg_.archive_file(date)}, dataset::keeping(dataset::kScalarSeries));
  return calib::pair_scalar(data, pre_, dataset::day_start_tai(day), dataset::day_start_tai(day + 1.0), o_.scalar.hk_coupling,
                            o_.pairing, stats);
}

Scalar::CurveDay Scalar::curve_day(const std::string& date, long revision, const std::vector<calib::ScalarPair>& pairs,
                                   const calib::PairingStats& pairing, const calib::ScalarParameters& daily_fit) const {
  CurveDay day{revision, {}, {}};
  calib::DayResult& r = day.stub;
  r.day_mjd2000 = std::floor(time::TaiTime::parse_iso_utc(date).mjd2000_utc());
  r.date = date;
  r.pairing = pairing;
  for (const auto& p : pairs) {
    r.fit.mean_t_sensor_degC += p.t_sensor_degC / static_cast<double>(pairs.size());
    r.fit.mean_t_electronics_degC += p.t_electronics_degC / static_cast<double>(pairs.size());
  }
  day.bins = spline::linearize_pairs(pairs, daily_fit, dataset::day_start_tai(r.day_mjd2000),
                                     dataset::day_start_tai(r.day_mjd2000 + 1.0), o_.scalar);
  return day;
}

// Every complete day ends a window, and each window's curve is fitted, in date order, whether
// the days completed one by one or many at once (a replay, a restart): the curves, and so the
// products, depend on the data only, not on when it arrived. A window is fitted again when
// the data of one of its days change. The days' pairs are made once while the windows slide
// (curve_days_), by the daily fit or, for a day calibrated before a restart, from the archive and
// fitted again (the same fit, so the same bins). A window's curve is fitted from its days'
// bins: the pairs linearized at their daily fits with those fits' Huber weights
// (spline::calibrate_scalar_spline on bins; docs/calibration.md gives what that changes).
void Scalar::refit_curve(const std::string& last_end) {
  std::vector<store::IngestDay> complete;
  for (auto& d : store_.ingest_days("", "", false))
    if (d.complete) complete.push_back(std::move(d));
  if (complete.empty()) return;
  std::map<std::pair<std::string, std::string>, long> fitted;  // window → newest source revision fitted
  for (const auto& c : store_.curves(store::Curve::scalar)) {
    long& r = fitted[{c.window_from, c.window_to}];
    r = std::max(r, c.source_revision);
  }
  for (const auto& end : complete) {
    if (stop_requested()) return;
    if (end.date > last_end) break;
    const double last_day = std::floor(time::TaiTime::parse_iso_utc(end.date).mjd2000_utc());
    // The trailing window of complete days, from its first day with data (the mission's start, a long gap).
    const std::string earliest =
        time::TaiTime::from_mjd2000_utc(last_day - std::ceil(cfg_.calibration.window_days) + 1.0).iso_utc(0).substr(0, 10);
    std::vector<const store::IngestDay*> window;
    long source = 0;
    for (const auto& d : complete) {
      if (d.date < earliest || d.date > end.date) continue;
      window.push_back(&d);
      source = std::max(source, d.revision);
    }
    const std::string from = window.front()->date;
    const std::string to = time::TaiTime::from_mjd2000_utc(last_day + 1.0).iso_utc(0).substr(0, 10);
    if (auto it = fitted.find({from, to}); it != fitted.end() && it->second >= source) continue;  // fresh
    const double first_day = std::floor(time::TaiTime::parse_iso_utc(from).mjd2000_utc());
    attempt("scalar_curve", from + "/" + to, [&] {
      for (auto it = curve_days_.begin(); it != curve_days_.end();) it = it->first < from ? curve_days_.erase(it) : std::next(it);
      std::vector<const spline::LinearizedBin*> bins;
      std::vector<std::vector<const spline::LinearizedBin*>> day_bins;
      std::vector<calib::DayResult> stubs;
      for (const store::IngestDay* d : window) {
        auto it = curve_days_.find(d->date);
        if (it == curve_days_.end() || it->second.revision != d->revision) {  // a day calibrated before a restart
          calib::PairingStats pairing;
          const std::vector<calib::ScalarPair> pairs = pair_day(d->date, pairing);
          const calib::ScalarResult fit = calib::calibrate_scalar(pairs, o_.scalar);
          it = curve_days_.insert_or_assign(d->date, curve_day(d->date, d->revision, pairs, pairing, fit.parameters)).first;
        }
        day_bins.emplace_back();
        for (const auto& b : it->second.bins) {
          bins.push_back(&b);
          day_bins.back().push_back(&b);
        }
        stubs.push_back(it->second.stub);
        if (stop_requested()) throw std::runtime_error("stopped");
      }
      spline::ScalarSplineOptions so;
      so.scalar = o_.scalar;
      so.knot_spacing_days = cfg_.calibration.knot_spacing_days;
      spline::ScalarSplineResult curve = spline::calibrate_scalar_spline(
          bins, dataset::day_start_tai(first_day), dataset::day_start_tai(last_day + 1.0), so);
      // How the curve fits each day's own pairs against the day's fit (the products' rule).
      std::vector<std::array<double, 2>> spans;
      for (const store::IngestDay* d : window) {
        const double n = std::floor(time::TaiTime::parse_iso_utc(d->date).mjd2000_utc());
        spans.push_back({dataset::day_start_tai(n), dataset::day_start_tai(n + 1.0)});
      }
      curve.fit.support = spline::unit_support(curve.fit, day_bins, spans);
      const auto days = spline::spline_days(curve, day_bins, stubs);
      nlohmann::json j = spline::spline_json(curve, days, cfg_.calibration.knot_spacing_days);
      std::vector<std::pair<std::string, nlohmann::json>> records;
      if (curve.fit.usable)
        for (const auto& d : j["days"]) records.emplace_back(d["date"].get<std::string>(), d);
      j.erase("days");  // stored once, as the day records
      const long rev = store_.put_curve(store::Curve::scalar, {from, to, j, kSoftware, cfg_.hash(), time::now_utc(), source, 0,
                                                               curve.fit.usable},
                                        records);
      fitted[{from, to}] = source;
      unit_done("scalar_curve", from + "/" + to);
      pub_.publish(bus::CurveDone{"scalar", from, to, rev, curve.fit.usable});
      // The linearization at the daily fits holds while the curve stays close to them; a day
      // whose fit is far from the curve (a poorly determined part day) shows here.
      if (curve.fit.usable && curve.linearization_bound_nT > 1e-3)
        spdlog::warn("event=scalar_curve_linearization window={}/{} bound_nT={:.3g} (above 0.001 nT)", from, to,
                     curve.linearization_bound_nT);
      if (curve.fit.usable) {
        spdlog::info(
            "event=scalar_curve window={}/{} revision={} usable=true pairs={} rms_nT={:.4f} linearization_bound_nT={:.2g} "
            "seconds={:.3f}",
            from, to, rev, curve.fit.n_used, curve.fit.rms, curve.linearization_bound_nT, curve.fit.solve_seconds);
      } else {
        spdlog::info("event=scalar_curve window={}/{} revision={} usable=false reason=\"{}\"", from, to, rev,
                     curve.fit.reason);
      }
    });
  }
}

}  // namespace fgmcal::pipeline
