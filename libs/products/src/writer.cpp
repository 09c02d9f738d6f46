// Which days need a product, and writing one (see writer.hpp).
#include "fgmcal/products/writer.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "fgmcal/calib/daily.hpp"
#include "fgmcal/core/fault.hpp"
#include "fgmcal/core/files.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/sha256.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/dataset/dataset.hpp"
#include "fgmcal/euler/day_geometry.hpp"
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

// The applicability rule's metrics (applicable.hpp): |δB|² averaged over the directions of a field
// of a typical magnitude at LEO, F = 45 µT (E[B_i B_j] = F²/3 δ_ij).
// Scalar (b, S, u in rad, at S ≈ 1 and u ≈ 0): δB = −δb − diag(B) δS + (0, B1 δu1, −B1 δu2 − B2 δu3),
// so E|δB|² = Σ δb² + F²/3 (Σ δS² + Σ δu²): diagonal, with no b–S term (E[B] = 0).
// Euler (3-2-3): δB = Σ_k δε_k a_k × B with a_α·a_γ = cos β and the others orthogonal, so
// E|δB|² = 2F²/3 δεᵀ A δε, A = [[1, 0, cos β], [0, 1, 0], [cos β, 0, 1]].
constexpr double kTypicalFieldNT = 45000.0;
Eigen::MatrixXd scalar_metric() {
  Eigen::VectorXd d(9);
  const double f2 = kTypicalFieldNT * kTypicalFieldNT / 3.0;
  d << 1.0, 1.0, 1.0, f2, f2, f2, f2, f2, f2;
  return d.asDiagonal();
}
Eigen::MatrixXd euler_metric(double beta_rad) {
  Eigen::Matrix3d a = Eigen::Matrix3d::Identity();
  a(0, 2) = a(2, 0) = std::cos(beta_rad);
  return 2.0 * kTypicalFieldNT * kTypicalFieldNT / 3.0 * a;
}

// A usable day record as the rule's unit fit: its parameters in the model's layout (angles in
// rad), the covariance from its σ and correlation matrix (identity when the record has none).
std::optional<UnitFit> scalar_unit(const calib::DayRecord& r, const json& j, double t0) {
  if (!r.usable) return std::nullopt;
  calib::ScalarOptions o;
  if (const auto it = j.find("options"); it != j.end() && it->is_object()) {
    o.time_shift = it->value("time_shift", false);
    o.hk_coupling = it->value("hk_coupling", false);
    o.temperature_terms = it->value("temperature_terms", false);
  }
  const calib::ScalarModel m(o);
  const Eigen::Index p = m.size();
  UnitFit f{t0, t0 + 86400.0, m.pack(r.parameters), {}};
  const Eigen::VectorXd sd = m.pack(r.sigma).cwiseAbs();
  Eigen::MatrixXd corr = Eigen::MatrixXd::Identity(p, p);
  if (const auto it = j.find("correlation"); it != j.end() && it->is_array() && static_cast<Eigen::Index>(it->size()) == p) {
    for (Eigen::Index a = 0; a < p; ++a)
      for (Eigen::Index b = 0; b < p; ++b) {
        const json& v = (*it)[static_cast<std::size_t>(a)][static_cast<std::size_t>(b)];
        if (v.is_number()) corr(a, b) = v.get<double>();
      }
  }
  f.cov = sd.asDiagonal() * corr * sd.asDiagonal();
  return f;
}

// A usable segment as the rule's unit fit: the angles [rad] with their correlated σ.
std::optional<UnitFit> euler_unit(const euler::SegmentSummary& g, double t0, double t1) {
  if (!g.usable) return std::nullopt;
  constexpr double kDeg = frames::kDegToRad;
  UnitFit f{t0, t1, Eigen::Vector3d(g.euler_deg[0] * kDeg, g.euler_deg[1] * kDeg, g.euler_deg[2] * kDeg), {}};
  Eigen::Vector3d var;
  for (int k = 0; k < 3; ++k) var[k] = std::pow(g.sigma_correlated_arcsec[k] * kDeg / 3600.0, 2);
  f.cov = var.asDiagonal();
  return f;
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

// What a plan knows of the history between plans (plans come on every result, and each looks at
// every day): the records by revision, the curves' windows and identities, and per day the
// inputs' identity with the fingerprint and version it gave. A plan then reads from the store only
// what changed, and builds a day's inputs (records parsed, curves read, JSON hashed) only when the
// identity of its inputs changed or its product is due.
struct Writer::Memo {
  std::string database;  ///< the store the memo is of
  long counter = 0;      ///< the store's revision counter at the last refresh (it only grows)
  /// An Euler segment: the record and residuals as text (a tenth of their parsed size), parsed
  /// again only for the days that apply them. The text is the dump of the parsed record, so
  /// parsing it gives the same JSON (and the same fingerprints).
  struct Seg {
    store::EulerRecord rec;  ///< without record and residuals (see the texts)
    std::string record, residuals;
    euler::SegmentSummary sum;
    double t0 = 0.0, t1 = 0.0;
    std::optional<UnitFit> fit;  ///< the rule's unit (usable segments)
    store::EulerRecord full() const {
      store::EulerRecord r = rec;
      r.record = json::parse(record);
      r.residuals = json::parse(residuals);
      return r;
    }
  };
  std::map<std::string, Seg> segs;  ///< by start
  struct Day {
    long revision = 0, number = 0;  ///< the store's revision; the day (MJD2000)
    std::string text;               ///< the record as text
    calib::DayRecord rec;
    std::optional<UnitFit> fit;     ///< the rule's unit (usable days)
  };
  std::map<std::string, Day> days;  ///< scalar days by date
  /// The usable curves of a kind (no JSON) by (window_to, revision descending): the order of the
  /// store's curve_covering and curve_ending_by, which these replace.
  std::array<std::vector<store::CurveRecord>, 2> curves;
  std::array<std::map<long, std::string>, 2> curve_ids;  ///< revision → curve_sha256
  /// Parsed curves by revision: those of the due days and the last few read.
  std::map<long, std::shared_ptr<const spline::ScalarSplineResult>> scalar_curves;
  std::map<long, std::shared_ptr<const spline::EulerSplineResult>> euler_curves;
  struct Inputs {
    std::string identity, fingerprint;
    long version = 0, file_version = 0;
  };
  std::map<std::string, Inputs> inputs;  ///< by date
  /// Days due whose inputs have not yet settled (Writer::set_settle): the identity of their
  /// inputs, since when it has been that, and since when the day has been due.
  struct Waiting {
    std::string identity;
    std::chrono::steady_clock::time_point since, first_due;
  };
  std::map<std::string, Waiting> waiting;  ///< by date

  static std::size_t at(store::Curve k) { return k == store::Curve::scalar ? 0 : 1; }

  void refresh(store::Store& s) {
    // Another store, or one made anew at the same path (its counter went back): start over.
    const long now_counter = s.revision();
    if (database != s.path() || now_counter < counter) {
      *this = Memo{};
      database = s.path();
    }
    counter = now_counter;
    std::map<std::string, Seg> next_segs;
    for (const auto& r : s.euler_revisions()) {
      auto it = segs.find(r.key);
      if (it != segs.end() && it->second.rec.revision == r.revision) {
        next_segs.emplace(r.key, std::move(it->second));
        continue;
      }
      auto e = s.euler_segment(r.key);
      if (!e) continue;  // removed since the list was read
      Seg g{{}, e->record.dump(), e->residuals.dump(), euler::read_segment_record(e->record), tai_of(e->start_utc),
            tai_of(e->end_utc), {}};
      g.fit = euler_unit(g.sum, g.t0, g.t1);
      e->record = nullptr;
      e->residuals = nullptr;
      g.rec = std::move(*e);
      next_segs.emplace(r.key, std::move(g));
    }
    segs.swap(next_segs);
    std::map<std::string, Day> next_days;
    for (const auto& r : s.scalar_revisions()) {
      auto it = days.find(r.key);
      if (it != days.end() && it->second.revision == r.revision) {
        next_days.emplace(r.key, std::move(it->second));
        continue;
      }
      auto d = s.scalar(r.key);
      if (!d) continue;
      Day day{d->revision, day_number(d->date), d->record.dump(), calib::read_day_record(d->record), {}};
      day.fit = scalar_unit(day.rec, d->record, tai_of(d->date));
      next_days.emplace(r.key, std::move(day));
    }
    days.swap(next_days);
    for (const auto kind : {store::Curve::scalar, store::Curve::euler}) {
      auto& v = curves[at(kind)];
      v.clear();
      for (auto& c : s.curves(kind, false))
        if (c.usable) v.push_back(std::move(c));
      std::sort(v.begin(), v.end(), [](const auto& a, const auto& b) {
        return a.window_to != b.window_to ? a.window_to < b.window_to : a.revision > b.revision;
      });
    }
  }

  /// The usable curve of the first window that holds the date, in its latest revision.
  const store::CurveRecord* covering(store::Curve kind, const std::string& date) const {
    const auto& v = curves[at(kind)];
    auto it = std::upper_bound(v.begin(), v.end(), date, [](const std::string& d, const auto& c) { return d < c.window_to; });
    for (; it != v.end(); ++it)
      if (it->window_from <= date) return &*it;
    return nullptr;
  }
  /// The latest usable curve whose window ends on or before the date.
  const store::CurveRecord* ending_by(store::Curve kind, const std::string& date) const {
    const auto& v = curves[at(kind)];
    auto it = std::upper_bound(v.begin(), v.end(), date, [](const std::string& d, const auto& c) { return d < c.window_to; });
    if (it == v.begin()) return nullptr;
    const std::string& end = std::prev(it)->window_to;
    while (it != v.begin() && std::prev(it)->window_to == end) --it;  // its latest revision
    return &*it;
  }
  /// The curve of a kind applied to day n (MJD2000): preferably the first usable curve whose
  /// window also holds the next day (the day then lies inside the curve, not at its end, where the
  /// spline is least constrained); until one exists, the first that holds the day. With `hold`, a
  /// day after every window gets the latest curve ending before it (applied at its end value).
  const store::CurveRecord* curve_for(store::Curve kind, long n, bool hold = false) const {
    auto date_of = [](long k) { return time::TaiTime::from_mjd2000_utc(static_cast<double>(k)).iso_utc(0).substr(0, 10); };
    const std::string day = date_of(n);
    const store::CurveRecord* c = covering(kind, date_of(n + 1));
    if (!c || c->window_from > day) c = covering(kind, day);
    if (!c && hold) c = ending_by(kind, day);
    return c;
  }

  /// A curve's identity (curve_sha256), read once per revision; the parsed curve is kept.
  const std::string& curve_id(store::Store& s, store::Curve kind, long revision) {
    auto& ids = curve_ids[at(kind)];
    if (auto it = ids.find(revision); it != ids.end()) return it->second;
    const auto c = s.curve(kind, revision);
    if (!c) throw std::runtime_error("curve revision " + std::to_string(revision) + " is no longer in the store");
    keep(kind, revision, *c);
    return ids[revision] = curve_sha256(*c);
  }
  void keep(store::Curve kind, long revision, const store::CurveRecord& c) {
    // The days come in date order and neighbouring days share their curves: a few are kept.
    constexpr std::size_t kKept = 8;
    const auto trim = [&](auto& cache) {
      for (auto it = cache.begin(); it != cache.end() && cache.size() > kKept;)
        it = it->second.use_count() == 1 && it->first != revision ? cache.erase(it) : std::next(it);
    };
    if (kind == store::Curve::scalar) {
      scalar_curves[revision] = std::make_shared<const spline::ScalarSplineResult>(spline::read_spline_json(c.curve));
      trim(scalar_curves);
    } else {
      euler_curves[revision] = std::make_shared<const spline::EulerSplineResult>(spline::read_euler_spline_json(c.curve));
      trim(euler_curves);
    }
  }
  auto& cache_of(const spline::ScalarSplineResult*) { return scalar_curves; }
  auto& cache_of(const spline::EulerSplineResult*) { return euler_curves; }
  template <class T>
  std::shared_ptr<const T> parsed(store::Store& s, store::Curve kind, long revision) {
    auto& cache = cache_of(static_cast<const T*>(nullptr));
    if (auto it = cache.find(revision); it != cache.end()) return it->second;
    const auto c = s.curve(kind, revision);
    if (!c) throw std::runtime_error("curve revision " + std::to_string(revision) + " is no longer in the store");
    keep(kind, revision, *c);
    return cache.at(revision);
  }
};

Writer::~Writer() = default;
Writer::Writer(Writer&&) noexcept = default;

Writer::Writer(const config::Config& c)
    : cfg_(c),
      pre_(auxdata::Preflight::read(c.paths.preflight)),
      model_files_(geomag::resolve_models(c.euler.models, c.paths.models)),
      memo_(std::make_unique<Memo>()) {
  model_ = geomag::FieldModel::load(model_files_);
  model_id_ = euler::model_files_id(model_files_);
  // Absolute, so that a product is recognised as up to date however its folder was named.
  cfg_.paths.products = fs::absolute(c.paths.products).lexically_normal().string();
  fs::create_directories(cfg_.paths.products);
}

std::string Writer::path(const std::string& date, long file_version) const {
  return (fs::path(cfg_.paths.products) /
          product_file_name("FGM_LR_1B", date, kProcessingBaseline, file_version, cfg_.products.format))
      .string();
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
  for (const auto& p : idx)
    files.push_back({{"kind", "indices"}, {"name", fs::path(p).filename().string()}, {"sha256", file_sha256(p)}});
  files.push_back({{"kind", "preflight"}, {"name", fs::path(cfg_.paths.preflight).filename().string()},
                   {"sha256", file_sha256(cfg_.paths.preflight)}});
  for (const auto& m : model_files_)
    files.push_back({{"kind", "model"}, {"name", fs::path(m).filename().string()}, {"sha256", file_sha256(m)}});
  return files;
}

std::vector<DueDay> Writer::plan(store::Store& s, const std::string& from, const std::string& to, bool dry,
                                 std::size_t limit) {
  // Indices may have been updated since the last plan.
  const std::string sig = folder_signature(cfg_.paths.indices);
  if (index_signature_ != sig || sig.empty()) {
    idx_ = auxdata::GeomagneticIndices();
    idx_.add_folder(cfg_.paths.indices);
    index_signature_ = sig;
  }
  Memo& m = *memo_;
  m.refresh(s);
  const auto now = std::chrono::steady_clock::now();
  if (!dry) next_settled_.reset();
  using store::Curve;
  using Seg = Memo::Seg;
  std::map<long, const Memo::Day*> usable;  // the usable scalar days by day number
  for (const auto& [date, day] : m.days)
    if (day.rec.usable) usable.emplace(day.number, &day);
  std::map<std::string, store::ProductRecord> have;
  for (auto& p : s.products(from, to, false)) have[p.date] = std::move(p);
  const json shared_files = input_files();  // the same for every day of this plan
  // What every day's inputs share: the files above and the indices they were read from.
  const std::string shared_id = sha256::of(shared_files.dump() + "|" + sig);
  const bool spline = cfg_.calibration.model == "spline";
  const auto rev = [](const store::CurveRecord* c) { return c ? std::to_string(c->revision) : std::string("-"); };

  std::vector<DueDay> due;
  for (const auto& [date, own] : m.days) {
    if (due.size() >= limit) break;
    if (!from.empty() && date < from) continue;
    if (!to.empty() && date >= to) break;
    std::error_code ec;
    const std::string archive = cfg_.archive_file(date);
    const auto octets = fs::file_size(archive, ec);
    if (ec) continue;  // no archive for the day
    const double t0 = tai_of(date), t1 = t0 + 86400.0;
    const long n = own.number;
    // The scalar calibration applied: the day's own, or the nearest usable day's.
    const Memo::Day* applied = nullptr;
    std::string scalar_reason;
    if (own.rec.usable) {
      applied = &own;
    } else {
      long best = LONG_MAX;
      for (const auto& [k, v] : usable)
        if (std::labs(k - n) < best) {  // ties: the earlier day (map order)
          best = std::labs(k - n);
          applied = v;
        }
      scalar_reason = own.rec.reason.empty() ? "not usable" : own.rec.reason;
    }
    if (!applied) continue;  // no usable scalar calibration anywhere yet
    // calibration.model = spline: the curve of the day (curve_for), and the previous day's when it
    // is another one (blended over the first hours of the day: continuous at midnight).
    const store::CurveRecord* sc = spline ? m.curve_for(Curve::scalar, n) : nullptr;
    const store::CurveRecord* sb = sc ? m.curve_for(Curve::scalar, n - 1) : nullptr;
    if (sb && sb->revision == sc->revision) sb = nullptr;
    // Euler: wait until a segment overlapping the day has been made; apply the usable ones
    // overlapping it, and the nearest usable before and after it for the samples not covered.
    bool made = false;
    const Seg* before = nullptr;
    const Seg* after = nullptr;
    std::vector<const Seg*> use;
    for (const auto& [start, g] : m.segs) {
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
    // The Euler curve of the day, chosen and blended as the scalar curve (a day after every window
    // holds on to the latest curve's end value: the newest days may have no usable segment).
    const store::CurveRecord* ec_now = spline ? m.curve_for(Curve::euler, n, true) : nullptr;
    const store::CurveRecord* ec_before = ec_now ? m.curve_for(Curve::euler, n - 1, true) : nullptr;
    if (ec_before && ec_before->revision == ec_now->revision) ec_before = nullptr;

    // The applicability rule's units (applicable.hpp): the usable days in the scalar curve's
    // window, else those within 6 days of the day, and the day applied; the usable segments
    // overlapping the Euler curve's window, else those within 6 days, and those applied.
    constexpr double kNearS = 6.0 * 86400.0;
    std::vector<const Memo::Day*> rule_days;
    {
      const double lo = sc ? tai_of(sc->window_from) : t0 - kNearS, hi = sc ? tai_of(sc->window_to) : t1 + kNearS;
      for (const auto& [k, v] : usable)
        if ((v->fit->t0 >= lo && v->fit->t0 < hi) || v == applied) rule_days.push_back(v);
    }
    std::vector<const Seg*> rule_segs;
    {
      const double lo = ec_now ? tai_of(ec_now->window_from) : t0 - kNearS, hi = ec_now ? tai_of(ec_now->window_to) : t1 + kNearS;
      for (const auto& [start, g] : m.segs)
        if (g.fit && ((g.t0 < hi && g.t1 > lo) || std::find(use.begin(), use.end(), &g) != use.end())) rule_segs.push_back(&g);
    }

    // The identity of the day's inputs: every revision and file its inputs below are made from.
    // Unchanged, with its product on disk in the version it gave, the day is up to date.
    std::string identity = shared_id + "|" + std::to_string(octets) + "|";
    identity += sc ? "curve " + rev(sc) + " " + rev(sb) : applied->rec.date + " " + std::to_string(applied->revision);
    for (const Seg* g : use) identity += "|" + g->rec.start_utc + " " + std::to_string(g->rec.revision);
    identity += "|curve " + rev(ec_now) + " " + rev(ec_before) + "|rule";
    for (const auto* v : rule_days) identity.append(" ").append(std::to_string(v->revision));
    identity += "|";
    for (const Seg* g : rule_segs) identity.append(" ").append(std::to_string(g->rec.revision));
    const auto have_it = have.find(date);
    const auto up_to_date = [&](long version, long file_version) {
      return have_it != have.end() && have_it->second.calibration_version == version &&
             have_it->second.path == path(date, file_version) && fs::exists(have_it->second.path, ec);
    };
    if (const auto k = m.inputs.find(date); k != m.inputs.end() && k->second.identity == identity && k->second.version > 0 &&
                                            up_to_date(k->second.version, k->second.file_version))
      continue;

    DueDay d;
    d.date = date;
    d.scalar_reason = scalar_reason;
    d.scalar = AppliedScalar{};
    AppliedScalar& S = d.scalar;
    // The scalar rule: the day's own fit, the curve, or the nearest day's fit.
    S.history.metric = scalar_metric();
    S.history.always_curve = cfg_.calibration.apply == "curve";
    for (const auto* v : rule_days) S.history.fits.push_back(*v->fit);
    if (sc) {
      S.rule_curve = m.parsed<spline::ScalarSplineResult>(s, Curve::scalar, sc->revision);
      S.history.curve = &S.rule_curve->fit;
      S.history.window_t0 = tai_of(sc->window_from);
      S.history.window_t1 = tai_of(sc->window_to);
    }
    S.decision = decide(S.history, t0, t1);
    const Memo::Day* ruled = S.decision.fit < rule_days.size() ? rule_days[S.decision.fit] : applied;
    S.date = ruled->rec.date;
    S.own_day = S.decision.own_data;
    S.parameters = ruled->rec.parameters;
    S.sigma = ruled->rec.sigma;
    d.scalar_record = json::parse(ruled->text);
    if (S.decision.source == Source::curve) {
      S.curve = S.rule_curve;
      const calib::ScalarResult noon = S.curve->at(0.5 * (t0 + t1));
      S.date = d.date;
      S.parameters = noon.parameters;
      S.sigma = noon.sigma;
      for (int k = 0; k < 3; ++k) {  // the rule's scaling of b, S, u (the layout's first nine)
        S.sigma.offsets_nT[k] *= S.decision.scale[k];
        S.sigma.sensitivities[k] *= S.decision.scale[3 + k];
        S.sigma.nonorthogonality_deg[k] *= S.decision.scale[6 + k];
      }
      S.curve_revision = sc->revision;
      S.curve_id = m.curve_id(s, Curve::scalar, sc->revision);
      S.curve_window = sc->window_from + "/" + sc->window_to;
      // The inputs name the curves by content: a refit to the same curve makes no new version.
      d.scalar_record = {{"model", "spline"}, {"curve_sha256", S.curve_id}, {"window", S.curve_window}};
      // Blended from the previous day's curve when the rule applied that one there.
      if (sb) {
        CalibrationHistory hp = S.history;
        auto before = m.parsed<spline::ScalarSplineResult>(s, Curve::scalar, sb->revision);
        hp.curve = &before->fit;
        hp.window_t0 = tai_of(sb->window_from);
        hp.window_t1 = tai_of(sb->window_to);
        if (decide(hp, t0 - 86400.0, t0).source == Source::curve) {
          S.curve_before = before;
          S.curve_before_revision = sb->revision;
          d.scalar_record["curve_before_sha256"] = m.curve_id(s, Curve::scalar, sb->revision);
          d.scalar_record["blend_s"] = S.blend_s;
        }
      }
    }
    d.scalar_record["rule"] = {{"source", source_name(S.decision.source)}, {"why", S.decision.why}};
    json seg_records = json::array();
    for (const Seg* g : use) {
      d.segments.push_back({g->t0, g->t1, g->rec.start_utc, g->rec.end_utc, g->sum.euler_deg, g->sum.sigma_correlated_arcsec});
      d.segment_records.push_back(g->full());
      seg_records.push_back(d.segment_records.back().record);
    }
    // The Euler rule: each part of the day with what applies to it.
    AppliedEulerRule& R = d.euler_rule;
    R.history.metric = euler_metric(rule_segs.empty() ? 0.0 : rule_segs.front()->fit->x[1]);
    R.history.always_curve = cfg_.calibration.apply == "curve";
    for (const Seg* g : rule_segs) R.history.fits.push_back(*g->fit);
    if (ec_now) {
      R.curve = m.parsed<spline::EulerSplineResult>(s, Curve::euler, ec_now->revision);
      R.history.curve = &R.curve->fit;
      R.history.window_t0 = tai_of(ec_now->window_from);
      R.history.window_t1 = tai_of(ec_now->window_to);
      R.history.curve_cov_factor = R.curve->correlation_time;
    }
    {
      std::vector<std::pair<double, double>> parts;
      for (const Seg* g : use)
        if (g->t0 < t1 && g->t1 > t0) parts.emplace_back(std::max(g->t0, t0), std::min(g->t1, t1));
      std::sort(parts.begin(), parts.end());
      std::vector<std::pair<double, double>> all;
      const auto uncovered = [&](double a, double b) {  // split at the curve's window end
        const double w = R.history.window_t1;
        if (ec_now && a < w && w < b) {
          all.emplace_back(a, w);
          all.emplace_back(w, b);
        } else {
          all.emplace_back(a, b);
        }
      };
      double at = t0;
      for (const auto& [a, b] : parts) {
        if (b <= at) continue;
        if (a > at) uncovered(at, a);
        all.emplace_back(std::max(a, at), b);
        at = b;
      }
      if (at < t1) uncovered(at, t1);
      for (const auto& [a, b] : all) R.spans.push_back({a, b, decide(R.history, a, b)});
    }
    json euler_rule = json::array();
    for (const auto& sp : R.spans)
      euler_rule.push_back({{"from_s", sp.t0 - t0}, {"to_s", sp.t1 - t0}, {"source", source_name(sp.decision.source)},
                            {"why", sp.decision.why}});
    // With an Euler curve, the segments whose part of the day the rule gives the curve report the
    // curve at that part's middle, with its correlated σ scaled as the rule scales it.
    json euler_curve = nullptr;
    bool curve_applies = false;
    for (const auto& sp : R.spans)
      curve_applies = curve_applies || sp.decision.source == Source::curve || sp.decision.source == Source::curve_end;
    if (ec_now && curve_applies) {
      auto& e = d.euler_curve;
      e.curve = R.curve;
      e.curve_revision = ec_now->revision;
      e.curve_id = m.curve_id(s, Curve::euler, ec_now->revision);
      e.curve_window = ec_now->window_from + "/" + ec_now->window_to;
      euler_curve = {{"model", "spline"}, {"curve_sha256", e.curve_id}, {"window", e.curve_window}};
      if (ec_before) {
        e.curve_before = m.parsed<spline::EulerSplineResult>(s, Curve::euler, ec_before->revision);
        e.curve_before_revision = ec_before->revision;
        euler_curve["curve_before_sha256"] = m.curve_id(s, Curve::euler, ec_before->revision);
        euler_curve["blend_s"] = e.blend_s;
      }
      for (auto& g : d.segments) {
        const double mid = 0.5 * (std::max(g.t0, t0) + std::min(g.t1, t1));
        const EulerSpan& sp = R.spans[R.span_at(mid)];
        if (sp.decision.source != Source::curve && sp.decision.source != Source::curve_end) continue;
        const auto& grid = e.curve->fit.grid;
        const euler::EulerResult r = e.curve->at(std::clamp(mid, grid.t0(), grid.t_end()));
        g.euler_deg = r.euler_deg;
        g.sigma_arcsec = r.sigma_correlated_arcsec;
        for (int k = 0; k < 3; ++k) g.sigma_arcsec[static_cast<std::size_t>(k)] *= sp.decision.scale[k];
      }
    }
    d.inputs = {{"layout", kProductLayout},
                {"baseline", kProcessingBaseline},
                {"software", kSoftware},
                {"date", d.date},
                {"scalar", {{"applied_day", d.scalar.date}, {"record", d.scalar_record}}},
                {"segments", seg_records},
                {"euler_curve", euler_curve},
                {"euler_rule", euler_rule},
                {"index_values_sha256", index_values_sha256(idx_, static_cast<double>(n))},
                {"selection", cfg_.euler.selection},
                {"model_nmax", cfg_.euler.model_nmax},
                {"files", json::array({{{"kind", "telemetry"},
                                         {"name", fs::path(archive).filename().string()},
                                         {"octets", static_cast<std::int64_t>(octets)}}})}};
    for (const auto& f : shared_files) d.inputs["files"].push_back(f);
    d.fingerprint = sha256::of(d.inputs.dump());
    const std::optional<long> known = s.find_product_version(d.date, d.fingerprint);
    const long known_file_version = known ? s.file_version(d.date, *known) : 0;
    // Up to date: this version, in this folder and format, on disk.
    if (known && up_to_date(*known, known_file_version)) {
      m.inputs[date] = {identity, d.fingerprint, *known, known_file_version};
      m.waiting.erase(date);
      continue;
    }
    if (!dry && settle_s_ > 0.0) {
      // Due: written once its inputs have been the same for settle_s (the next day's results,
      // a few seconds away in a replay or a catch-up, would otherwise make it again at once),
      // and at the latest 10 × settle_s after it fell due.
      const auto settle = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::duration<double>(settle_s_));
      auto [w, first] = m.waiting.try_emplace(date);
      if (first) w->second.first_due = now;
      if (first || w->second.identity != identity) {
        w->second.identity = identity;
        w->second.since = now;
      }
      const auto ready = std::min(w->second.since + settle, w->second.first_due + 10 * settle);
      if (now < ready) {
        next_settled_ = next_settled_ ? std::min(*next_settled_, ready) : ready;
        continue;
      }
    }
    d.calibration_version = known ? *known : dry ? 0 : s.product_version(d.date, d.fingerprint, d.inputs);
    d.file_version = known ? known_file_version : dry ? 0 : s.file_version(d.date, d.calibration_version);
    m.inputs[date] = {identity, d.fingerprint, d.calibration_version, d.file_version};
    if (!dry) m.waiting.erase(date);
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
  in.euler_rule = d.euler_rule;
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
  meta.baseline = kProcessingBaseline;
  meta.file_version = d.file_version;
  meta.generation_date = time::now_utc();
  meta.input_files = d.inputs.at("files");
  // The telemetry archive with its SHA-256 (ICD §7.3; its octets and time are in the identity).
  for (auto& f : meta.input_files)
    if (f.at("kind") == "telemetry") f["sha256"] = file_sha256(cfg_.archive_file(d.date));
  meta.scalar = d.scalar;
  meta.scalar_reason = d.scalar_reason;
  meta.segments = d.segments;
  meta.segment_records = d.segment_records;
  meta.euler_curve = d.euler_curve;
  meta.euler_rule = d.euler_rule;
  meta.selection_name = cfg_.euler.selection;
  meta.selection = in.selection;
  for (const auto& m : model_files_) meta.model_files.push_back(fs::path(m).filename().string());
  meta.model_nmax = cfg_.euler.model_nmax;

  json files = json::array();
  const std::string main = path(d.date, d.file_version);
  std::string main_sha;
  if (cfg_.products.format == "cdf") {
    main_sha = write_product_cdf(main, cols, meta);
    files.push_back({{"kind", "cdf"}, {"path", main}, {"sha256", main_sha}});
  } else {
    main_sha = write_product_csv(main, cols, meta);
    files.push_back({{"kind", "csv"}, {"path", main}, {"sha256", main_sha}});
  }
  const fs::path dir = cfg_.paths.products;
  const std::string cal_cdf = (dir / product_file_name("FGM_CAL_1B", d.date, kProcessingBaseline, d.file_version, "cdf")).string();
  const std::string cal_json =
      (dir / product_file_name("FGM_CAL_1B", d.date, kProcessingBaseline, d.file_version, "json")).string();
  meta.product_file = fs::path(main).filename().string();
  meta.product_sha256 = main_sha;
  files.push_back({{"kind", "calibration_cdf"}, {"path", cal_cdf}, {"sha256", write_calibration_cdf(cal_cdf, cols, meta)}});
  files.push_back({{"kind", "calibration_json"}, {"path", cal_json}, {"sha256", write_calibration_json(cal_json, cols, meta)}});
  // ICD §7: beside each file its SHA-256 in sha256sum's format, so that `sha256sum -c` checks it.
  const std::size_t written = files.size();
  for (std::size_t k = 0; k < written; ++k) {
    const std::string p = files[k].at("path"), side = p + ".sha256";
    files::write_atomic(side, files[k].at("sha256").get<std::string>() + "  " + fs::path(p).filename().string() + "\n");
    files.push_back({{"kind", "sha256"}, {"path", side}});
  }

  // Recorded in one transaction; then the files of the version it supersedes go.
  std::vector<std::string> old;
  for (const auto& p : s.products(d.date, d.date + "~"))
    if (p.date == d.date)
      for (const auto& f : p.files.empty() ? json::array({{{"path", p.path}}}) : p.files) old.push_back(f.at("path"));
  store::ProductRecord rec{d.date, main, d.calibration_version, static_cast<long>(cols.n), meta.generation_date, main_sha, files};
  if (export_) return rec;
  fault::point("products.written");  // the files written, not yet recorded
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
