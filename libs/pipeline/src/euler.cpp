// The Euler-estimation service (see euler.hpp).
#include "fgmcal/pipeline/euler.hpp"

#include <cmath>
#include <filesystem>
#include <map>
#include <optional>

#include "dates.hpp"
#include "fgmcal/euler/day_geometry.hpp"
#include "fgmcal/geomag/io.hpp"
#include "fgmcal/spline/euler_spline.hpp"
#include "fgmcal/version.hpp"

namespace fgmcal::pipeline {

Euler::Euler(const config::Config& c, zmq::context_t* shared)
    : Service(c, "euler", c.endpoints.euler, {c.endpoints.scalar, c.endpoints.ingest},
              {bus::topic::scalar_done, bus::topic::indices}, shared),
      pre_(auxdata::Preflight::read(c.paths.preflight)),
      model_(geomag::FieldModel::load(geomag::resolve_models(c.euler.models, c.paths.models))) {
  o_.segment_days = c.euler.segment_days;
  o_.selection = euler::Selection::preset(c.euler.selection);
  o_.selection_name = c.euler.selection;
  o_.euler.external_dst = c.euler.external == "dst";
  o_.geometry.model_nmax = c.euler.model_nmax;
  if (c.euler.geometry_cache) {
    o_.geometry.cache_file = [this](const std::string& date) { return cfg_.geometry_file(date); };
    o_.geometry.model_id = euler::model_files_id(geomag::resolve_models(c.euler.models, c.paths.models));
  }
}

namespace {
// How a segment's geometry was had: read from the day cache, written to it, or in memory.
const char* geometry_of(const euler::GeometryStats& g) {
  return g.cache_read > 0 ? "read" : g.cache_written > 0 ? "written" : "memory";
}

// The input revision a segment's bins file was computed from (−1: none, or unreadable).
long bins_tag(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return -1;
  try {
    return spline::read_bins_tag(path);  // the header only: looked at for every segment on every pass
  } catch (const std::exception& e) {
    spdlog::warn("event=euler_bins_unreadable file=\"{}\" reason=\"{}\"", path, e.what());
    return -1;
  }
}

// Bins of a segment: 6 h, or the segment divided into equal bins of at most 6 h, so that
// every segment start (and so every knot of a window's grid) lies on a bin boundary.
double bin_seconds(double segment_days) {
  const double len = segment_days * 86400.0;
  return len / std::ceil(len / spline::kEulerBinSeconds - 1e-9);
}
}  // namespace

void Euler::work(const bus::Message*) {
  const auto scal = store_.scalar_revisions();
  if (scal.empty()) return;
  std::map<std::string, long> computed;  // date → revision of its scalar result
  for (const auto& s : scal) computed[s.key] = s.revision;
  std::map<std::string, long> done;  // segment start → the newest input revision it was computed from
  for (const auto& e : store_.euler_revisions()) done[e.key] = e.source_revision;
  // Index files read after a segment was computed may change its selection: recompute then.
  long indices = 0;
  for (const auto& f : store_.index_files()) indices = std::max(indices, f.revision);
  const bool spline = cfg_.calibration.model == "spline";
  bool computed_any = false;
  const double first = time::TaiTime::parse_iso_utc(scal.front().key).mjd2000_utc();
  const double last = time::TaiTime::parse_iso_utc(scal.back().key).mjd2000_utc() + 1.0;
  for (double a = first; a + o_.segment_days <= last + 1e-9; a += o_.segment_days) {
    if (stop_requested()) return;
    const double b = a + o_.segment_days;
    std::vector<std::string> dates;
    long newest = indices;
    bool all = true;
    for (double d = a; d < b - 1e-9; d += 1.0) {
      const std::string date = dates::of_mjd2000(d);
      dates.push_back(date);
      const auto it = computed.find(date);
      if (it == computed.end()) {
        all = false;
        break;
      }
      newest = std::max(newest, it->second);
    }
    if (!all) continue;
    const std::string start = time::TaiTime::from_mjd2000_utc(a).iso_utc(0);
    const auto it = done.find(start);
    // With the spline, also when the segment's bins are not kept (a restart after a change of model).
    if (it != done.end() && it->second >= newest && (!spline || bins_tag(cfg_.euler_bins_file(start)) == it->second))
      continue;
    computed_any |= attempt("euler_segment", start, [&] { run_segment(a, b, dates, start, newest); });
  }
  if (computed_any) store_periodograms();
  if (spline && !stop_requested()) refit_curve();
}

// As the scalar curves: every usable segment ends a window, and each window's curve is fitted in
// time order (again when one of its segments is recomputed), so that the curves depend on the
// data only. A window is fitted from its segments' bins (their selected samples linearized at
// the segments' fits, written when the segment was computed). The window ends with a usable segment: segments after it hold too few selected
// samples (disturbed days) and would leave the curve's last knot interval without data.
void Euler::refit_curve() {
  const auto segs = store_.euler_segment_index();  // no record is parsed: a window reads its segments' bins files
  std::map<std::pair<std::string, std::string>, long> fitted;  // window → newest source revision fitted
  for (const auto& c : store_.curves(store::Curve::euler)) {
    long& r = fitted[{c.window_from, c.window_to}];
    r = std::max(r, c.source_revision);
  }
  for (const auto& last : segs) {
    if (stop_requested()) return;
    if (!last.usable) continue;
    fit_curve_window(segs, last, fitted);
  }
}

void Euler::fit_curve_window(const std::vector<store::SegmentIndex>& segs, const store::SegmentIndex& last,
                             std::map<std::pair<std::string, std::string>, long>& fitted) {
  const double last_end = time::TaiTime::parse_iso_utc(last.end_utc).mjd2000_utc();
  const double window_start = last_end - std::ceil(cfg_.calibration.window_days);
  std::vector<const store::SegmentIndex*> window;
  long source = 0;
  for (const auto& g : segs) {
    const double a = time::TaiTime::parse_iso_utc(g.start_utc).mjd2000_utc();
    if (a < window_start - 1e-9 || a >= last_end - 1e-9) continue;
    window.push_back(&g);
    source = std::max(source, g.revision);
  }
  if (window.empty()) return;
  const std::string from = window.front()->start_utc.substr(0, 10);
  const std::string to = window.back()->end_utc.substr(0, 10);
  if (auto it = fitted.find({from, to}); it != fitted.end() && it->second >= source) return;  // fresh
  attempt("euler_curve", from + "/" + to, [&] {
    std::vector<spline::LinearizedBin> held;  // the window's bins, in segment order
    std::vector<std::array<double, 2>> bounds;
    std::vector<std::size_t> firsts;  // each segment's first bin in `held`
    double tau_sum = 0.0, tau_weight = 0.0;
    for (const store::SegmentIndex* g : window) {
      firsts.push_back(held.size());
      long tag = -1;
      double tau = 1.0;
      std::vector<spline::LinearizedBin> b = spline::read_bins(cfg_.euler_bins_file(g->start_utc), tag, tau);
      if (tag != g->source_revision)
        throw std::runtime_error("the bins of segment " + g->start_utc + " are of input revision " + std::to_string(tag) +
                                 ", the segment of " + std::to_string(g->source_revision));
      for (auto& x : b) {
        tau_sum += tau * static_cast<double>(x.used);
        tau_weight += static_cast<double>(x.used);
        held.push_back(std::move(x));
      }
      bounds.push_back({time::TaiTime::parse_iso_utc(g->start_utc).mjd2000_utc(),
                        time::TaiTime::parse_iso_utc(g->end_utc).mjd2000_utc()});
      if (stop_requested()) throw std::runtime_error("stopped");
    }
    std::vector<const spline::LinearizedBin*> bins;
    for (const auto& b : held) bins.push_back(&b);
    spline::EulerSplineOptions so;
    so.euler = o_.euler;
    so.knot_spacing_days = cfg_.calibration.knot_spacing_days;
    const double t0 = time::TaiTime::from_mjd2000_utc(bounds.front()[0]).seconds_since_1958();
    const double t1 = time::TaiTime::from_mjd2000_utc(bounds.back()[1]).seconds_since_1958();
    spline::EulerSplineResult curve = spline::estimate_euler_spline(
        bins, o_.euler.external_dst, o_.euler.q1_induction, tau_weight > 0.0 ? tau_sum / tau_weight : 1.0, t0, t1, so);
    // How the curve fits each segment's own samples against the segment's fit (the products' rule).
    std::vector<std::vector<const spline::LinearizedBin*>> unit_bins;
    std::vector<std::array<double, 2>> spans;
    for (std::size_t k = 0; k < window.size(); ++k) {
      const std::size_t end = k + 1 < firsts.size() ? firsts[k + 1] : held.size();
      unit_bins.emplace_back(bins.begin() + static_cast<std::ptrdiff_t>(firsts[k]), bins.begin() + static_cast<std::ptrdiff_t>(end));
      spans.push_back({time::TaiTime::from_mjd2000_utc(bounds[k][0]).seconds_since_1958(),
                       time::TaiTime::from_mjd2000_utc(bounds[k][1]).seconds_since_1958()});
    }
    curve.fit.support = spline::unit_support(curve.fit, unit_bins, spans);
    nlohmann::json j = spline::euler_spline_json(curve, bounds, cfg_.calibration.knot_spacing_days);
    std::vector<std::pair<std::string, nlohmann::json>> records;
    if (curve.fit.usable)
      for (const auto& g : j["segments"]) records.emplace_back(g["start_utc"].get<std::string>(), g);
    j.erase("segments");  // stored once, as the segment records
    const long rev = store_.put_curve(store::Curve::euler,
                                      {from, to, j, kSoftware, cfg_.hash(), time::now_utc(), source, 0, curve.fit.usable},
                                      records);
    fitted[{from, to}] = source;
    unit_done("euler_curve", from + "/" + to);
    pub_.publish(bus::CurveDone{"euler", from, to, rev, curve.fit.usable});
    if (curve.fit.usable) {
      const auto mid = curve.at(0.5 * (t0 + t1));
      spdlog::info("event=euler_curve window={}/{} revision={} usable=true samples={} rms_nT={:.4f} alpha_mid={:.7f} "
                   "beta_mid={:.7f} gamma_mid={:.7f} linearization_bound_nT={:.2g} seconds={:.3f}",
                   from, to, rev, curve.fit.n_used, curve.fit.rms, mid.euler_deg[0], mid.euler_deg[1], mid.euler_deg[2],
                   curve.linearization_bound_nT, curve.fit.solve_seconds);
      if (curve.linearization_bound_nT > 1e-3)
        spdlog::warn("event=euler_curve_linearization window={}/{} bound_nT={:.3g} (above 0.001 nT)", from, to,
                     curve.linearization_bound_nT);
    } else {
      spdlog::info("event=euler_curve window={}/{} revision={} usable=false reason=\"{}\"", from, to, rev, curve.fit.reason);
    }
  });
}

void store_periodograms(store::Store& s) {
  std::vector<double> t;
  std::array<std::vector<double>, 3> y;
  for (const auto& g : s.euler_angles()) {
    t.push_back(0.5 * (time::TaiTime::parse_iso_utc(g.start_utc).mjd2000_utc() +
                       time::TaiTime::parse_iso_utc(g.end_utc).mjd2000_utc()));
    for (int k = 0; k < 3; ++k) y[k].push_back(g.euler_deg[k]);
  }
  if (t.size() < 6) return;
  const char* names[3] = {"alpha", "beta", "gamma"};
  for (int k = 0; k < 3; ++k) {
    const euler::Periodogram p = euler::series_periodogram(t, y[k]);  // as fgmcal periodogram and the report
    s.put_periodogram({names[k], static_cast<long>(t.size()), p.period_days, p.power, p.false_alarm, ""});
  }
}

// The periodogram of each angle's series so far.
void Euler::store_periodograms() { pipeline::store_periodograms(store_); }

void Euler::run_segment(double a, double b, const std::vector<std::string>& dates, const std::string& start,
                        long source_revision) {
  std::vector<std::string> files;
  for (const auto& d : dates) files.push_back(cfg_.archive_file(d));
  auto data = dataset::load_archive(files, dataset::keeping(dataset::kVectorSeries));
  euler::ScalarByDay scalar;
  for (const auto& d : dates) {
    const auto s = store_.scalar(d);
    if (s) {
      const auto p = calib::parameters_by_day(nlohmann::json::array({s->record}));
      scalar.insert(p.begin(), p.end());
    }
  }
  auxdata::GeomagneticIndices idx;
  for (const auto& r : idx.add_folder(cfg_.paths.indices)) {
    for (const auto& p : r.problems) log_.warn("index_file_problem", "{}", p);
  }
  euler::RunOptions o = o_;
  std::optional<spline::EulerColumns> kept;  // calibration.model = spline: the selected samples, kept for the curve
  if (cfg_.calibration.model == "spline") {
    o.on_samples = [&](double, const std::vector<euler::VectorSample>& s) {
      kept.emplace(o_.euler.external_dst, o_.euler.q1_induction);
      kept->append_selected(s);
    };
  }
  const euler::SegmentResult seg = euler::run_segment(std::move(data), scalar, pre_, model_, idx, a, b, o, nullptr, nullptr, nullptr);
  if (kept) {
    // What the curve's windows use: the samples linearized at this segment's fit, written
    // before the record (a record never names bins not yet written).
    const std::string f = cfg_.euler_bins_file(start);
    std::filesystem::create_directories(std::filesystem::path(f).parent_path());
    const double ta = time::TaiTime::from_mjd2000_utc(a).seconds_since_1958();
    const double tb = time::TaiTime::from_mjd2000_utc(b).seconds_since_1958();
    const double tau = seg.fit.usable && std::isfinite(seg.fit.correlation_time) ? seg.fit.correlation_time : 1.0;
    spline::write_bins(f, source_revision, tau,
                       spline::linearize_samples(*kept, seg.fit, ta, tb, o_.euler, bin_seconds(o_.segment_days)));
  }
  for (const auto& p : seg.geometry.cache_problems) log_.warn("geometry_cache_unwritten", "{}", p);
  if (seg.geometry.cache_written > 0 && cfg_.euler.geometry_cache_days > 0) {
    // Retention: the files of the geometry_cache_days days up to this segment's first stay.
    const double day = std::floor(time::TaiTime::parse_iso_utc(start.substr(0, 10)).mjd2000_utc());
    const std::string oldest =
        time::TaiTime::from_mjd2000_utc(day - (cfg_.euler.geometry_cache_days - 1)).iso_utc(0).substr(0, 10);
    const std::string folder = std::filesystem::path(cfg_.geometry_file(oldest)).parent_path().string();
    if (const std::size_t n = euler::prune_geometry_files(folder, oldest); n > 0)
      spdlog::info("event=geometry_cache_pruned files={} before={}", n, oldest);
  }
  const nlohmann::json rec = euler::segment_json(seg);
  const std::string end = rec["end_utc"];
  store_.put_euler({start, end, rec, rec.value("residuals", nlohmann::json::object()), kSoftware, cfg_.hash(), time::now_utc(),
                    source_revision});
  unit_done("euler_segment", start);
  pub_.publish(bus::EulerDone{start, end, seg.fit.usable});
  if (seg.fit.usable) {
    spdlog::info("event=euler_done start={} usable=true alpha={:.7f} beta={:.7f} gamma={:.7f} geometry={}", start,
                 seg.fit.euler_deg[0], seg.fit.euler_deg[1], seg.fit.euler_deg[2], geometry_of(seg.geometry));
  } else {
    spdlog::info("event=euler_done start={} usable=false reason=\"{}\" geometry={}", start, seg.fit.reason,
                 geometry_of(seg.geometry));
  }
}

}  // namespace fgmcal::pipeline
