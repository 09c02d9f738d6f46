// The Euler-angle estimation segment by segment, the segment record (written
// and read only here), validation totals and the series statistics (see run.hpp).
#include "fgmcal/euler/run.hpp"

#include <algorithm>
#include <cmath>
#include <mutex>

#include "fgmcal/core/parallel.hpp"

namespace fgmcal::euler {

namespace {
std::string iso(double mjd2000) { return time::TaiTime::from_mjd2000_utc(mjd2000).iso_utc(0); }
}  // namespace

namespace {
// `release`: the dataset to free once the samples are built (it is `d`), or null.
SegmentResult segment(const dataset::Dataset& d, dataset::Dataset* release, const ScalarByDay& scalar,
                      const auxdata::Preflight& pre, const geomag::FieldModel& model,
                      const auxdata::GeomagneticIndices& idx, double a, double b, const RunOptions& o,
                      std::map<std::string, std::size_t>* counts, ResidualStats* mt, ResidualStats* vt) {
  SegmentResult seg;
  seg.start_mjd2000 = a;
  seg.end_mjd2000 = b;
  const double t0 = time::TaiTime::from_mjd2000_utc(a).seconds_since_1958();
  const double t1 = time::TaiTime::from_mjd2000_utc(b).seconds_since_1958();
  // Only the selected samples are kept (the fit and the residuals use no others); the
  // selection's counts and the equator crossings come with the geometry's statistics.
  GeometryOptions go = o.geometry;
  go.keep_selected = &o.selection;
  auto samples = build_samples(d, scalar, pre, model, idx, t0, t1, go, seg.geometry);
  if (release) *release = dataset::Dataset{};
  auto c = apply_selection(samples, o.selection);
  for (const auto& [k, v] : seg.geometry.unselected_by) c[k] += v;
  if (counts)
    for (const auto& [k, v] : c) (*counts)[k] += v;
  if (o.on_samples) o.on_samples(a, samples);
  seg.fit = estimate_euler(samples, o.euler);
  if (!seg.fit.usable) {
    // Say where the data went: the geometry that could not be built, or the criterion that removed most.
    const auto& g = seg.geometry;
    if (g.built == 0) {
      seg.fit.reason += "; of " + std::to_string(g.fgm) + " FGM samples none had geometry (no scalar calibration " +
                        std::to_string(g.no_scalar) + ", no attitude " + std::to_string(g.no_attitude) + ", no position " +
                        std::to_string(g.no_position) + ")";
    } else {
      const auto most = std::max_element(c.begin(), c.end(), [](const auto& x, const auto& y) { return x.second < y.second; });
      if (most != c.end() && most->second > 0) {
        seg.fit.reason += "; of " + std::to_string(g.built) + " samples, " + std::to_string(most->second) +
                          " removed by the " + most->first + " criterion";
      }
    }
  }
  // Local time of the ascending node: the northward equator crossing nearest the middle.
  const double mid = 0.5 * (t0 + t1);
  double best = 1e300;
  for (const auto& x : seg.geometry.ascending) {
    if (std::abs(x.t - mid) < best) {
      best = std::abs(x.t - mid);
      seg.ascending_node_lt_h = x.lt_h;
      seg.ascending_node_mlt_h = x.mlt_h;
    }
  }
  if (seg.fit.usable) {
    seg.model_residuals = model_residuals(samples, seg.fit, o.euler);
    seg.vfm_residuals = vfm_residuals(samples, seg.fit, pre.vfm_euler_deg);
    if (mt) mt->merge(seg.model_residuals);
    if (vt) vt->merge(seg.vfm_residuals);
  }
  return seg;
}
}  // namespace

SegmentResult run_segment(const dataset::Dataset& d, const ScalarByDay& scalar, const auxdata::Preflight& pre,
                          const geomag::FieldModel& model, const auxdata::GeomagneticIndices& idx, double a, double b,
                          const RunOptions& o, std::map<std::string, std::size_t>* counts, ResidualStats* mt,
                          ResidualStats* vt) {
  return segment(d, nullptr, scalar, pre, model, idx, a, b, o, counts, mt, vt);
}

SegmentResult run_segment(dataset::Dataset&& d, const ScalarByDay& scalar, const auxdata::Preflight& pre,
                          const geomag::FieldModel& model, const auxdata::GeomagneticIndices& idx, double a, double b,
                          const RunOptions& o, std::map<std::string, std::size_t>* counts, ResidualStats* mt,
                          ResidualStats* vt) {
  return segment(d, &d, scalar, pre, model, idx, a, b, o, counts, mt, vt);
}

nlohmann::json segment_json(const SegmentResult& s) {
  const auto& f = s.fit;
  nlohmann::json j = {{"record_version", kSegmentRecordVersion},
                      {"start_utc", iso(s.start_mjd2000)},
                      {"end_utc", iso(s.end_mjd2000)},
                      {"n_used", f.n_used},
                      {"n_rejected", f.n_rejected},
                      {"n_downweighted", f.n_downweighted},
                      {"converged", f.converged},
                      {"usable", f.usable},
                      {"iterations", f.iterations},
                      {"euler_deg", f.euler_deg},
                      {"sigma_arcsec", f.sigma_arcsec},
                      {"sigma_correlated_arcsec", f.sigma_correlated_arcsec},
                      {"correlation_time_samples", f.correlation_time},
                      {"robust_sigma_nT", f.robust_sigma_nT},
                      {"rms_fgm_nT", {f.residual_fgm[0].rms, f.residual_fgm[1].rms, f.residual_fgm[2].rms}},
                      {"geometry", {{"fgm", s.geometry.fgm}, {"built", s.geometry.built}, {"no_scalar", s.geometry.no_scalar},
                                    {"no_attitude", s.geometry.no_attitude}, {"no_position", s.geometry.no_position}}}};
  j["ascending_node_mlt_h"] = std::isfinite(s.ascending_node_mlt_h) ? nlohmann::json(s.ascending_node_mlt_h) : nlohmann::json();
  j["ascending_node_lt_h"] = std::isfinite(s.ascending_node_lt_h) ? nlohmann::json(s.ascending_node_lt_h) : nlohmann::json();
  if (!f.usable) {
    // An unusable segment is never stored as numbers: its estimates are null beside the reason.
    j["reason"] = f.reason;
    for (const char* k : {"euler_deg", "sigma_arcsec", "sigma_correlated_arcsec", "correlation_time_samples", "robust_sigma_nT",
                          "rms_fgm_nT"})
      j[k] = nullptr;
  }
  // With their histograms: the report's Figs. 3 and 4 sum them over the segments.
  if (f.usable) j["residuals"] = {{"model", residual_json(s.model_residuals, true)}, {"vfm", residual_json(s.vfm_residuals, true)}};
  if (f.usable && f.external_sigma_nT[0] > 0.0) {
    j["external_nT"] = {{"q10", f.external_nT[0]}, {"q11", f.external_nT[1]}, {"s11", f.external_nT[2]},
                        {"q10_dst", f.external_nT[3]}, {"q11_dst", f.external_nT[4]}, {"s11_dst", f.external_nT[5]}};
  }
  return j;
}

nlohmann::json residual_json(const ResidualStats& r, bool histogram) {
  nlohmann::json j;
  const char* names[4] = {"N", "E", "C", "F"};
  for (int k = 0; k < 4; ++k) j[names[k]] = robust::to_json(r.necf[k], histogram);
  return j;
}

nlohmann::json series_json(const std::vector<SegmentResult>& segs) {
  std::vector<double> t;
  std::array<std::vector<double>, 3> y;
  for (const auto& s : segs) {
    if (!s.fit.usable) continue;
    t.push_back(0.5 * (s.start_mjd2000 + s.end_mjd2000));
    for (int k = 0; k < 3; ++k) y[k].push_back(s.fit.euler_deg[k]);
  }
  nlohmann::json j;
  std::array<double, 3> mean{}, scatter{};
  for (int k = 0; k < 3; ++k) {
    double m = 0;
    for (double v : y[k]) m += v;
    m = y[k].empty() ? 0.0 : m / y[k].size();
    double ss = 0;
    for (double v : y[k]) ss += (v - m) * (v - m);
    mean[k] = m;
    scatter[k] = y[k].size() > 1 ? std::sqrt(ss / (y[k].size() - 1)) * 3600.0 : 0.0;
  }
  j["n_usable"] = t.size();
  j["mean_euler_deg"] = t.empty() ? nlohmann::json() : nlohmann::json(mean);
  j["scatter_arcsec"] = t.size() > 1 ? nlohmann::json(scatter) : nlohmann::json();
  const char* names[3] = {"alpha", "beta", "gamma"};
  if (t.size() >= 6) {
    const double span = t.back() - t.front();
    const double step = segs.size() > 1 ? segs[0].end_mjd2000 - segs[0].start_mjd2000 : 1.0;
    for (int k = 0; k < 3; ++k) {
      const Periodogram p = lomb_scargle(t, y[k], std::max(2.5 * step, 2.0), std::max(span, 3.0 * step));
      j["periodogram"][names[k]] = {{"period_days", p.period_days}, {"power", p.power}, {"false_alarm", p.false_alarm}};
    }
  } else {
    for (int k = 0; k < 3; ++k) j["periodogram"][names[k]] = nullptr;
  }
  return j;
}

nlohmann::json run(const dataset::Dataset& d, const ScalarByDay& scalar, const auxdata::Preflight& pre,
                   const geomag::FieldModel& model, const auxdata::GeomagneticIndices& idx, const RunOptions& o) {
  nlohmann::json out;
  out["segments"] = nlohmann::json::array();
  std::vector<SegmentResult> segs;
  std::map<std::string, std::size_t> counts;
  ResidualStats mt, vt;
  if (!d.fgm.empty()) {
    const auto w0 = static_cast<std::int64_t>(d.fgm.front().t), w1 = static_cast<std::int64_t>(d.fgm.back().t);
    double first = std::floor(time::TaiTime::from_seconds(w0).mjd2000_utc());
    double last = time::TaiTime::from_seconds(w1).mjd2000_utc();
    if (o.from_mjd2000) first = std::max(first, std::floor(*o.from_mjd2000));
    if (o.to_mjd2000) last = std::min(last, *o.to_mjd2000);
    // A segment length of 0 (or less) is the whole period.
    const double step = o.segment_days > 0.0 ? o.segment_days : std::ceil(last) - first;
    std::vector<double> starts;
    for (double a = first; a < last; a += step) starts.push_back(a);
    // Each segment with its own tallies, merged in order afterwards: the same for any thread count.
    segs.resize(starts.size());
    std::vector<std::map<std::string, std::size_t>> seg_counts(starts.size());
    std::vector<ResidualStats> seg_mt(starts.size()), seg_vt(starts.size());
    std::mutex m;
    std::size_t done = 0;
    parallel::for_each_index(starts.size(), o.threads, [&](std::size_t i) {
      const double a = starts[i];
      segs[i] = run_segment(d, scalar, pre, model, idx, a, std::min(a + step, std::ceil(last)), o, &seg_counts[i], &seg_mt[i],
                            &seg_vt[i]);
      if (!o.progress) return;
      std::lock_guard<std::mutex> lock(m);
      o.progress(++done, starts.size(), iso(a).substr(0, 16));
    });
    for (std::size_t i = 0; i < starts.size(); ++i) {
      out["segments"].push_back(segment_json(segs[i]));
      for (const auto& [k, v] : seg_counts[i]) counts[k] += v;
      mt.merge(seg_mt[i]);
      vt.merge(seg_vt[i]);
    }
  }
  const nlohmann::json series = series_json(segs);
  out["mean_euler_deg"] = series["mean_euler_deg"];
  out["scatter_arcsec"] = series["scatter_arcsec"];
  out["periodogram"] = series["periodogram"];
  out["residuals"] = {{"model", residual_json(mt)}, {"vfm", residual_json(vt)}};
  out["selection"] = counts;
  out["selection"]["preset"] = o.selection_name;
  out["external"] = o.euler.external_dst ? "dst" : "none";
  return out;
}

SegmentSummary read_segment_record(const nlohmann::json& j) {
  SegmentSummary s;
  s.start_utc = j.value("start_utc", std::string("?"));
  try {
    const int version = j.value("record_version", 1);  // records before versioning are version 1, same keys
    if (version > kSegmentRecordVersion) {
      throw std::runtime_error("record version " + std::to_string(version) + " is newer than this program's " +
                               std::to_string(kSegmentRecordVersion));
    }
    s.end_utc = j.at("end_utc").get<std::string>();
    s.usable = j.at("usable").get<bool>();
    s.reason = j.value("reason", std::string());
    if (s.usable) {
      s.euler_deg = j.at("euler_deg").get<std::array<double, 3>>();
      s.sigma_arcsec = j.at("sigma_arcsec").get<std::array<double, 3>>();
      s.sigma_correlated_arcsec = j.contains("sigma_correlated_arcsec") && j["sigma_correlated_arcsec"].is_array()
                                      ? j["sigma_correlated_arcsec"].get<std::array<double, 3>>()
                                      : s.sigma_arcsec;
    }
    if (j.contains("ascending_node_mlt_h") && j["ascending_node_mlt_h"].is_number()) {
      s.ascending_node_mlt_h = j["ascending_node_mlt_h"].get<double>();
    }
  } catch (const std::exception& e) {
    throw std::runtime_error("Euler segment record " + s.start_utc + ": " + e.what());
  }
  return s;
}

}  // namespace fgmcal::euler
