// Which days need a product, and writing one (see writer.hpp).
#include "fgmcal/products/writer.hpp"

#include "fgmcal/euler/day_geometry.hpp"


#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "fgmcal/calib/daily.hpp"
#include "fgmcal/core/files.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/sha256.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/dataset/dataset.hpp"
#include "fgmcal/euler/run.hpp"
#include "fgmcal/geomag/io.hpp"
#include "fgmcal/products/files.hpp"
#include "fgmcal/version.hpp"

namespace fgmcal::products {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

double tai_of(const std::string& iso) {
  return time::TaiTime::parse_iso_utc(iso).seconds_since_1958();
}

long day_number(const std::string& date) {
  return static_cast<long>(std::floor(time::TaiTime::parse_iso_utc(date).mjd2000_utc() + 1e-9));
}

// The curve of a kind applied to day n (MJD2000): preferably the first usable curve whose window
// also holds the next day (the day then lies inside the curve, not at its end, where the spline is
// least constrained); until one exists, the first that holds the day. With `hold`, a day after
// every window gets the latest curve ending before it (applied at its end value). The days come in
// date order and neighbouring days share their curves: the cache keeps the curves a due day holds
// and the last few read, so that a plan over the whole history holds a few curves, not all.
template <class T>
using CurveCache = std::map<long, std::shared_ptr<const T>>;
template <class T, class Read>
std::optional<std::pair<store::CurveRecord, std::shared_ptr<const T>>> curve_for(store::Store& s, store::Curve kind, long n,
                                                                                 CurveCache<T>& cache, Read read,
                                                                                 bool hold = false) {
  auto date_of = [](long k) { return time::TaiTime::from_mjd2000_utc(static_cast<double>(k)).iso_utc(0).substr(0, 10); };
  const std::string day = date_of(n);
  auto c = s.curve_covering(kind, date_of(n + 1));
  if (!c || c->window_from > day) c = s.curve_covering(kind, day);
  if (!c && hold) c = s.curve_ending_by(kind, day);
  if (!c) return std::nullopt;
  std::shared_ptr<const T> curve = cache[c->revision];
  if (!curve) {
    curve = cache[c->revision] = std::make_shared<const T>(read(c->curve));
    constexpr std::size_t kKept = 8;
    if (cache.size() > kKept)
      for (auto it = cache.begin(); it != cache.end() && cache.size() > kKept;)
        it = it->second.use_count() == 1 ? cache.erase(it) : std::next(it);  // `curve` holds this one
  }
  return std::pair{std::move(*c), std::move(curve)};
}

// What identifies a curve in the products: its window and coefficients (not the store's revision,
// which depends on the order things were computed in).
std::string curve_sha256(const store::CurveRecord& c) {
  return sha256::of(c.window_from + "/" + c.window_to + c.curve.at("coefficients").dump());
}

// The index values the day's Flags_Q depend on, every 10 minutes from an hour before to an hour after.
std::string index_values_sha256(const auxdata::GeomagneticIndices& idx, double day_mjd) {
  std::vector<double> v;
  for (int k = -6; k <= 150; ++k) {
    const double m = day_mjd + k / 144.0;
    for (double x : {idx.kp(m), idx.dst(m), idx.ddst_dt(m), idx.imf_by(m)}) v.push_back(std::isfinite(x) ? x : -9.999e99);
  }
  return sha256::of(v.data(), v.size() * sizeof(double));
}

std::string folder_signature(const std::string& dir) {
  std::ostringstream s;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (!e.is_regular_file()) continue;
    s << e.path().filename().string() << ':' << e.file_size() << ':'
      << e.last_write_time().time_since_epoch().count() << ';';
  }
  return s.str();
}

}  // namespace

Writer::Writer(const config::Config& c)
    : cfg_(c),
      pre_(auxdata::Preflight::read(c.paths.preflight)),
      model_files_(geomag::resolve_models(c.euler.models, c.paths.models)) {
  model_ = geomag::FieldModel::load(model_files_);
  model_id_ = euler::model_files_id(model_files_);
  // Absolute, so that a product is recognised as up to date however its folder was named.
  cfg_.paths.products = fs::absolute(c.paths.products).lexically_normal().string();
  fs::create_directories(cfg_.paths.products);
}

std::string Writer::path(const std::string& date, long version) const {
  return (fs::path(cfg_.paths.products) / product_file_name("FGM_LR_1B", date, version, cfg_.products.format)).string();
}

std::string Writer::file_sha256(const std::string& p) {
  std::error_code ec;
  const auto size = fs::file_size(p, ec);
  const auto mtime = fs::last_write_time(p, ec).time_since_epoch().count();
  const std::string key = std::to_string(size) + ":" + std::to_string(mtime);
  auto it = hash_cache_.find(p);
  if (it != hash_cache_.end() && it->second.first == key) return it->second.second;
  const std::string h = sha256::of_file(p);
  hash_cache_[p] = {key, h};
  return h;
}

json Writer::input_files() {
  json files = json::array();
  std::error_code ec;
  std::vector<std::string> idx;
  for (const auto& e : fs::directory_iterator(cfg_.paths.indices, ec))
    if (e.is_regular_file()) idx.push_back(e.path().string());
  std::sort(idx.begin(), idx.end());
  for (const auto& p : idx) files.push_back({{"kind", "indices"}, {"name", fs::path(p).filename().string()}});
  files.push_back({{"kind", "preflight"}, {"name", fs::path(cfg_.paths.preflight).filename().string()},
                   {"sha256", file_sha256(cfg_.paths.preflight)}});
  for (const auto& m : model_files_)
    files.push_back({{"kind", "model"}, {"name", fs::path(m).filename().string()}, {"sha256", file_sha256(m)}});
  return files;
}

std::vector<DueDay> Writer::plan(store::Store& s, const std::string& from, const std::string& to, bool dry) {
  // Indices may have been updated since the last plan.
  const std::string sig = folder_signature(cfg_.paths.indices);
  if (index_signature_ != sig || sig.empty()) {
    idx_ = auxdata::GeomagneticIndices();
    idx_.add_folder(cfg_.paths.indices);
    index_signature_ = sig;
  }
  // The history is read one record at a time and kept compact: a record's JSON as text
  // (a tenth of its parsed size), parsed again only for the days that apply it. Over 200 days
  // the parsed records alone would be ~40 MB. The text is the dump of the parsed record, so
  // parsing it gives the same JSON (and the same fingerprints).
  struct Seg {
    store::EulerRecord rec;  ///< without record and residuals (see the texts)
    std::string record, residuals;
    euler::SegmentSummary sum;
    double t0, t1;
    store::EulerRecord full() const {
      store::EulerRecord r = rec;
      r.record = json::parse(record);
      r.residuals = json::parse(residuals);
      return r;
    }
  };
  std::vector<Seg> segs;
  s.euler_segments("", "", [&](store::EulerRecord& e) {
    Seg g{{}, e.record.dump(), e.residuals.dump(), euler::read_segment_record(e.record), tai_of(e.start_utc), tai_of(e.end_utc)};
    e.record = nullptr;
    e.residuals = nullptr;
    g.rec = std::move(e);
    segs.push_back(std::move(g));
  });
  // Every scalar day read once: the usable ones by day number (their record as text), and those
  // of [from, to).
  std::map<long, std::pair<std::string, calib::DayRecord>> usable;
  std::vector<std::pair<std::string, calib::DayRecord>> in_range;  // date, record
  s.scalar_days("", "", [&](store::ScalarRecord& d) {
    calib::DayRecord r = calib::read_day_record(d.record);
    if (r.usable) usable.emplace(day_number(d.date), std::pair{d.record.dump(), r});
    if ((from.empty() || d.date >= from) && (to.empty() || d.date < to)) in_range.emplace_back(d.date, std::move(r));
  });
  std::map<std::string, store::ProductRecord> have;
  for (auto& p : s.products(from, to)) have[p.date] = p;
  CurveCache<spline::ScalarSplineResult> curves;  // read once per plan, by revision
  CurveCache<spline::EulerSplineResult> euler_curves;
  const auto read_scalar = [](const json& j) { return spline::read_spline_json(j); };
  const auto read_euler = [](const json& j) { return spline::read_euler_spline_json(j); };
  const json shared_files = input_files();  // the same for every day of this plan

  std::vector<DueDay> due;
  for (const auto& [date, own] : in_range) {
    std::error_code ec;
    const std::string archive = cfg_.archive_file(date);
    if (!fs::exists(archive, ec)) continue;
    const double t0 = time::TaiTime::parse_iso_utc(date).seconds_since_1958(), t1 = t0 + 86400.0;
    DueDay d;
    d.date = date;
    // The scalar calibration applied: the day's own, or the nearest usable day's.
    const long n = day_number(date);
    const std::pair<std::string, calib::DayRecord>* applied = nullptr;
    if (own.usable) {
      applied = &usable.at(n);
    } else {
      long best = LONG_MAX;
      for (const auto& [k, v] : usable)
        if (std::labs(k - n) < best) {  // ties: the earlier day (map order)
          best = std::labs(k - n);
          applied = &v;
        }
      d.scalar_reason = own.reason.empty() ? "not usable" : own.reason;
    }
    if (!applied) continue;  // no usable scalar calibration anywhere yet
    d.scalar = AppliedScalar{};
    d.scalar.date = applied->second.date;
    d.scalar.own_day = own.usable;
    d.scalar.parameters = applied->second.parameters;
    d.scalar.sigma = applied->second.sigma;
    d.scalar_record = json::parse(applied->first);
    // calibration.model = spline: the curve of the day (curve_for), and the previous day's when it
    // is another one (blended over the first hours of the day: continuous at midnight).
    if (cfg_.calibration.model == "spline") {
      if (auto c = curve_for(s, store::Curve::scalar, n, curves, read_scalar)) {
        const calib::ScalarResult noon = c->second->at(0.5 * (t0 + t1));
        d.scalar.date = d.date;
        d.scalar.own_day = true;
        d.scalar.parameters = noon.parameters;
        d.scalar.sigma = noon.sigma;
        d.scalar.curve = c->second;
        d.scalar.curve_revision = c->first.revision;
        d.scalar.curve_id = curve_sha256(c->first);
        d.scalar.curve_window = c->first.window_from + "/" + c->first.window_to;
        d.scalar_reason.clear();
        // The inputs name the curves by content: a refit to the same curve makes no new version.
        d.scalar_record = {{"model", "spline"}, {"curve_sha256", d.scalar.curve_id}, {"window", d.scalar.curve_window}};
        if (auto b = curve_for(s, store::Curve::scalar, n - 1, curves, read_scalar); b && b->first.revision != c->first.revision) {
          d.scalar.curve_before = b->second;
          d.scalar.curve_before_revision = b->first.revision;
          d.scalar_record["curve_before_sha256"] = curve_sha256(b->first);
          d.scalar_record["blend_s"] = d.scalar.blend_s;
        }
      }
    }
    // Euler: wait until a segment overlapping the day has been made; apply the usable ones
    // overlapping it, and the nearest usable before and after it for the samples not covered.
    bool made = false;
    const Seg* before = nullptr;
    const Seg* after = nullptr;
    std::vector<const Seg*> use;
    for (const auto& g : segs) {
      if (g.t0 < t1 && g.t1 > t0) {
        made = true;
        if (g.sum.usable) use.push_back(&g);
      } else if (g.sum.usable && g.t1 <= t0 && (!before || g.t1 > before->t1)) {
        before = &g;
      } else if (g.sum.usable && g.t0 >= t1 && (!after || g.t0 < after->t0)) {
        after = &g;
      }
    }
    if (!made) continue;
    // Neighbours only where the overlapping usable segments leave part of the day uncovered.
    std::vector<std::pair<double, double>> cover;
    for (const Seg* g : use) cover.emplace_back(g->t0, g->t1);
    std::sort(cover.begin(), cover.end());
    double reach = t0;
    for (const auto& [a, b] : cover)
      if (a <= reach) reach = std::max(reach, b);
    if (reach < t1) {
      if (before) use.insert(use.begin(), before);
      if (after) use.push_back(after);
    }
    if (use.empty()) continue;  // no usable segment anywhere yet
    json seg_records = json::array();
    for (const Seg* g : use) {
      d.segments.push_back({g->t0, g->t1, g->rec.start_utc, g->rec.end_utc, g->sum.euler_deg, g->sum.sigma_arcsec});
      d.segment_records.push_back(g->full());
      seg_records.push_back(d.segment_records.back().record);
    }
    // calibration.model = spline: the Euler curve of the day, chosen and blended as the scalar curve
    // (a day after every window holds on to the latest curve's end value: the newest days may have
    // no usable segment); the segments applied then report the curve at their middle, with its
    // correlated σ.
    json euler_curve = nullptr;
    if (cfg_.calibration.model == "spline") {
      if (auto c = curve_for(s, store::Curve::euler, n, euler_curves, read_euler, true)) {
        auto& ec = d.euler_curve;
        ec.curve = c->second;
        ec.curve_revision = c->first.revision;
        ec.curve_id = curve_sha256(c->first);
        ec.curve_window = c->first.window_from + "/" + c->first.window_to;
        euler_curve = {{"model", "spline"}, {"curve_sha256", ec.curve_id}, {"window", ec.curve_window}};
        if (auto b = curve_for(s, store::Curve::euler, n - 1, euler_curves, read_euler, true); b && b->first.revision != ec.curve_revision) {
          ec.curve_before = b->second;
          ec.curve_before_revision = b->first.revision;
          euler_curve["curve_before_sha256"] = curve_sha256(b->first);
          euler_curve["blend_s"] = ec.blend_s;
        }
        for (auto& g : d.segments) {
          const auto& grid = ec.curve->fit.grid;
          const euler::EulerResult r =
              ec.curve->at(std::clamp(0.5 * (std::max(g.t0, t0) + std::min(g.t1, t1)), grid.t0(), grid.t_end()));
          g.euler_deg = r.euler_deg;
          g.sigma_arcsec = r.sigma_correlated_arcsec;
        }
      }
    }
    d.inputs = {{"layout", kProductLayout},
                {"date", d.date},
                {"scalar", {{"applied_day", d.scalar.date}, {"record", d.scalar_record}}},
                {"segments", seg_records},
                {"euler_curve", euler_curve},
                {"index_values_sha256", index_values_sha256(idx_, static_cast<double>(n))},
                {"selection", cfg_.euler.selection},
                {"model_nmax", cfg_.euler.model_nmax},
                {"files", json::array({{{"kind", "telemetry"},
                                         {"name", fs::path(archive).filename().string()},
                                         {"octets", static_cast<std::int64_t>(fs::file_size(archive, ec))}}})}};
    for (const auto& f : shared_files) d.inputs["files"].push_back(f);
    d.fingerprint = sha256::of(d.inputs.dump());
    d.calibration_version = dry ? s.find_product_version(d.date, d.fingerprint).value_or(0)
                                : s.product_version(d.date, d.fingerprint, d.inputs);
    // Up to date: this version, in this folder and format, on disk.
    const auto it = have.find(d.date);
    if (it != have.end() && it->second.calibration_version == d.calibration_version &&
        it->second.path == path(d.date, d.calibration_version) && fs::exists(it->second.path, ec))
      continue;
    due.push_back(std::move(d));
  }
  return due;
}

store::ProductRecord Writer::write(store::Store& s, const DueDay& d, const std::atomic<bool>* cancel) {
  const double t0 = time::TaiTime::parse_iso_utc(d.date).seconds_since_1958(), t1 = t0 + 86400.0;
  const double m0 = static_cast<double>(day_number(d.date));
  dataset::LoadOptions lo;
  lo.from_mjd2000 = m0 - 1.0 / 1440.0;  // a minute either side: attitude and CDSM neighbours at midnight
  lo.to_mjd2000 = m0 + 1.0 + 1.0 / 1440.0;
  // The VFM is not in the product. With the day's geometry in the cache the attitude and
  // position series are not needed either: read without them first, and again with them on a miss.
  const std::string geometry_file = cfg_.euler.geometry_cache ? cfg_.geometry_file(d.date) : "";
  std::error_code fe;
  const bool try_cache = !geometry_file.empty() && fs::exists(geometry_file, fe);
  constexpr dataset::Series kWithGeometry{true, true, true, true, false, true};  // all but the VFM
  constexpr dataset::Series kWithoutGeometry{true, true, false, false, false, true};  // FGM, CDSM, HK
  lo.keep = try_cache ? kWithoutGeometry : kWithGeometry;
  dataset::Dataset data = dataset::load_archive({cfg_.archive_file(d.date)}, lo);
  DayInputs in;
  in.data = &data;
  in.preflight = &pre_;
  in.indices = &idx_;
  in.scalar = d.scalar;
  in.segments = d.segments;
  in.euler_curve = d.euler_curve;
  in.selection = euler::Selection::preset(cfg_.euler.selection);
  in.cancel = cancel;
  in.geometry_file = geometry_file;
  in.model = &model_;
  in.model_nmax = cfg_.euler.model_nmax;
  in.model_node_spacing_s = euler::GeometryOptions{}.model_node_spacing_s;
  in.model_id = model_id_;
  if (try_cache) {
    in.geometry = open_geometry(in, t0, t1);
    if (!in.geometry) {
      lo.keep = kWithGeometry;
      data = dataset::load_archive({cfg_.archive_file(d.date)}, lo);
    }
  }
  geomag::EvalOptions lenient;
  lenient.extrapolate = true;
  const auto g = model_.coefficients(geomag::Source::internal, m0, lenient);
  if (g.size() >= 3) in.dipole_axis = frames::dipole_axis(g[0], g[1], g[2]);
  const DayColumns cols = compute_day(in, t0, t1);
  last_counts_ = cols.counts;
  last_geometry_ = cols.geometry;

  ProductMeta meta;
  meta.date = d.date;
  meta.calibration_version = d.calibration_version;
  meta.generation_date = time::now_utc();
  meta.input_files = d.inputs.at("files");
  meta.scalar = d.scalar;
  meta.scalar_reason = d.scalar_reason;
  meta.segments = d.segments;
  meta.segment_records = d.segment_records;
  meta.euler_curve = d.euler_curve;
  meta.selection_name = cfg_.euler.selection;
  meta.selection = in.selection;
  for (const auto& m : model_files_) meta.model_files.push_back(fs::path(m).filename().string());
  meta.model_nmax = cfg_.euler.model_nmax;

  json files = json::array();
  const std::string main = path(d.date, d.calibration_version);
  std::string main_sha;
  if (cfg_.products.format == "cdf") {
    main_sha = write_product_cdf(main, cols, meta);
    files.push_back({{"kind", "cdf"}, {"path", main}, {"sha256", main_sha}});
  } else {
    main_sha = write_product_csv(main, cols, meta);
    files.push_back({{"kind", "csv"}, {"path", main}, {"sha256", main_sha}});
  }
  const fs::path dir = cfg_.paths.products;
  const std::string cal_cdf = (dir / product_file_name("FGM_CAL_1B", d.date, d.calibration_version, "cdf")).string();
  const std::string cal_json = (dir / product_file_name("FGM_CAL_1B", d.date, d.calibration_version, "json")).string();
  meta.product_file = fs::path(main).filename().string();
  meta.product_sha256 = main_sha;
  files.push_back({{"kind", "calibration_cdf"}, {"path", cal_cdf}, {"sha256", write_calibration_cdf(cal_cdf, cols, meta)}});
  files.push_back({{"kind", "calibration_json"}, {"path", cal_json}, {"sha256", write_calibration_json(cal_json, cols, meta)}});

  // Recorded in one transaction; then the files of the version it supersedes go.
  std::vector<std::string> old;
  for (const auto& p : s.products(d.date, d.date + "~"))
    if (p.date == d.date)
      for (const auto& f : p.files.empty() ? json::array({{{"path", p.path}}}) : p.files) old.push_back(f.at("path"));
  store::ProductRecord rec{d.date, main, d.calibration_version, static_cast<long>(cols.n), meta.generation_date, main_sha, files};
  s.put_product(rec);
  // Only files of this products folder are superseded (a reprocessing into another folder
  // leaves the pipeline's files alone).
  for (const auto& o : old) {
    bool current = false;
    for (const auto& f : files) current = current || f.at("path") == o;
    std::error_code ec;
    if (!current && fs::equivalent(fs::path(o).parent_path(), fs::path(cfg_.paths.products), ec)) fs::remove(o, ec);
  }
  return rec;
}

}  // namespace fgmcal::products
