// The scalar calibration as B-splines in time (see scalar_spline.hpp); the
// fit itself is fit_spline (fit.hpp).
#include "fgmcal/spline/scalar_spline.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>

#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/paged.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/dataset/dataset.hpp"

namespace fgmcal::spline {
namespace {
constexpr double kDeg = frames::kDegToRad;
}

// A block of columns: in memory, or (spilled) in an unnamed file read back a page at a time.
struct PairColumns::Block {
  static constexpr std::uint64_t kAbsent = ~std::uint64_t{0};
  const std::uint64_t id = paged::new_source_id();  ///< the key of the threads' pages
  Columns c;                                        ///< the columns while in memory
  paged::File file;                                 ///< the file once spilled
  std::size_t n = 0;                                ///< pairs once spilled (the block no longer changes)
  std::array<std::uint64_t, 6> offset{};            ///< of t, b, f, db, dT, hk in the file (kAbsent: not held)
  std::vector<double> page_t;                       ///< spilled: the time of each page's first pair
  double t_last = 0.0;                              ///< spilled: the time of the last pair
  [[nodiscard]] bool spilled() const { return file.is_open(); }
};

namespace {

thread_local paged::Page<PairColumns::Columns> tl_page;  // the page of spilled pairs this thread read last

template <class T>
void read_column(const PairColumns::Block& b, int col, std::size_t lo, std::size_t count, std::vector<T>& v) {
  const std::uint64_t at = b.offset[static_cast<std::size_t>(col)];
  if (at == PairColumns::Block::kAbsent) {
    v.clear();
  } else {
    b.file.read_rows(v, at, lo, count);
  }
}

// The page of spilled block b holding its pair k, read into this thread's page when it is not there.
std::pair<const PairColumns::Columns*, std::size_t> page_of(const PairColumns::Block& b, std::size_t k) {
  const std::size_t row = tl_page.hold(b.id, k, b.n, [&](std::size_t lo, std::size_t hi, PairColumns::Columns& c) {
    read_column(b, 0, lo, hi - lo, c.t);
    read_column(b, 1, lo, hi - lo, c.b);
    read_column(b, 2, lo, hi - lo, c.f);
    read_column(b, 3, lo, hi - lo, c.db);
    read_column(b, 4, lo, hi - lo, c.dT);
    read_column(b, 5, lo, hi - lo, c.hk);
  });
  return {&tl_page.c, row};
}

}  // namespace

std::pair<const PairColumns::Columns*, std::size_t> PairColumns::columns(std::size_t i) const {
  const auto [kb, k] = paged::locate(ends_, i);
  const Block& b = *blocks_[kb];
  if (!b.spilled()) return {&b.c, k};
  return page_of(b, k);
}

PairColumns::Block& PairColumns::writable() {
  if (blocks_.empty() || blocks_.back().use_count() > 1 || blocks_.back()->spilled()) {
    blocks_.push_back(std::make_shared<Block>());
    ends_.push_back(size());
  }
  return *blocks_.back();
}

void PairColumns::reserve(std::size_t n) {
  Columns& b = writable().c;
  b.t.reserve(n);
  b.b.reserve(n);
  b.f.reserve(n);
  if (o_.time_shift) b.db.reserve(n);
  if (o_.temperature_terms) b.dT.reserve(n);
  if (o_.hk_coupling) b.hk.reserve(n);
}

void PairColumns::append(const calib::ScalarPair& p) {
  if (size() > 0 && p.t < t(size() - 1)) throw std::invalid_argument("spline pairs: times must not decrease");
  Columns& b = writable().c;
  b.t.push_back(p.t);
  b.b.push_back(p.b_cdsm_nT);
  b.f.push_back(p.f_nT);
  if (o_.time_shift) b.db.push_back(p.db_cdsm_dt);
  if (o_.temperature_terms) b.dT.push_back(p.dt_sensor_degC);
  if (o_.hk_coupling) b.hk.push_back(p.hk);
  ++ends_.back();
}

void PairColumns::append(const PairColumns& o) {
  if (o.size() == 0) return;
  if (size() > 0 && o.t(0) < t(size() - 1)) throw std::invalid_argument("spline pairs: times must not decrease");
  const std::size_t base = size();
  for (std::size_t k = 0; k < o.blocks_.size(); ++k) {
    const std::size_t n = o.ends_[k] - paged::part_begin(o.ends_, k);
    if (n == 0) continue;
    blocks_.push_back(o.blocks_[k]);
    ends_.push_back(base + o.ends_[k]);
  }
}

std::size_t PairColumns::lower_index(double x) const {
  for (std::size_t kb = 0; kb < blocks_.size(); ++kb) {
    const std::size_t base = paged::part_begin(ends_, kb), count = ends_[kb] - base;
    if (count == 0) continue;
    const Block& b = *blocks_[kb];
    if (!b.spilled()) {
      const auto first = b.c.t.begin(), last = first + static_cast<std::ptrdiff_t>(count);
      if (*(last - 1) < x) continue;
      return base + static_cast<std::size_t>(std::lower_bound(first, last, x) - first);
    }
    if (b.t_last < x) continue;  // a spilled block no longer changes: count == b.n
    // The first page starting at or after x; the pair sought is in the page before it, or starts it.
    const auto q = static_cast<std::size_t>(std::lower_bound(b.page_t.begin(), b.page_t.end(), x) - b.page_t.begin());
    if (q == 0) return base;
    const auto [c, k0] = page_of(b, (q - 1) * kPage);
    return base + (q - 1) * kPage + k0 + static_cast<std::size_t>(std::lower_bound(c->t.begin(), c->t.end(), x) - c->t.begin());
  }
  return size();
}

void PairColumns::spill(const std::string& dir) {
  for (std::size_t kb = 0; kb < blocks_.size(); ++kb) {
    Block& b = *blocks_[kb];
    if (b.spilled() || b.c.t.empty()) continue;
    paged::File file = paged::File::unnamed(dir);
    std::array<std::uint64_t, 6> offset{};
    std::uint64_t at = 0;
    auto put = [&](int col, const auto& v) {
      offset[static_cast<std::size_t>(col)] = v.empty() ? Block::kAbsent : at;
      file.write_at(v.data(), v.size() * sizeof(v[0]), at);
      at += v.size() * sizeof(v[0]);
    };
    put(0, b.c.t);
    put(1, b.c.b);
    put(2, b.c.f);
    put(3, b.c.db);
    put(4, b.c.dT);
    put(5, b.c.hk);
    b.n = b.c.t.size();
    b.page_t.clear();
    for (std::size_t k = 0; k < b.n; k += kPage) b.page_t.push_back(b.c.t[k]);
    b.t_last = b.c.t.back();
    b.offset = offset;
    b.c = Columns{};  // frees the columns
    b.file = std::move(file);
  }
}

std::size_t PairColumns::pairs_in_memory() const {
  std::size_t n = 0;
  for (std::size_t kb = 0; kb < blocks_.size(); ++kb)
    if (!blocks_[kb]->spilled()) n += ends_[kb] - paged::part_begin(ends_, kb);
  return n;
}

calib::ScalarPair PairColumns::pair(std::size_t i) const {
  const auto [b, k] = columns(i);
  calib::ScalarPair p;
  p.t = b->t[k];
  p.b_cdsm_nT = b->b[k];
  p.f_nT = b->f[k];
  if (o_.time_shift) p.db_cdsm_dt = b->db[k];
  if (o_.temperature_terms) p.dt_sensor_degC = b->dT[k];
  if (o_.hk_coupling) p.hk = b->hk[k];
  return p;
}

namespace {

// The scalar model over pair columns: one residual per pair.
class ScalarSplineModel final : public SplineModel {
 public:
  ScalarSplineModel(const PairColumns& pairs, const calib::ScalarModel& m) : pairs_(pairs), m_(m) {}
  [[nodiscard]] int parameters() const override { return m_.size(); }
  [[nodiscard]] int components() const override { return 1; }
  [[nodiscard]] std::size_t size() const override { return pairs_.size(); }
  [[nodiscard]] double time(std::size_t i) const override { return pairs_.t(i); }
  [[nodiscard]] bool valid(std::size_t i) const override {
    const calib::ScalarPair p = pairs_.pair(i);
    bool ok = std::isfinite(p.t) && std::isfinite(p.b_cdsm_nT) && p.b_cdsm_nT > 0.0 && std::isfinite(p.db_cdsm_dt) &&
              std::isfinite(p.dt_sensor_degC);
    for (double f : p.f_nT) ok = ok && std::isfinite(f);
    for (double h : p.hk) ok = ok && std::isfinite(h);
    return ok;
  }
  void evaluate(std::size_t i, const double* x, double* r, double* J) const override {
    *r = m_.residual(m_.prepare(x), pairs_.pair(i), J);
  }

 private:
  const PairColumns& pairs_;
  const calib::ScalarModel& m_;
};

// The scalar model over a span of pairs, for linearize (one x at a time: its trigonometry is
// prepared once for it).
class ScalarSpanModel final : public SplineModel {
 public:
  ScalarSpanModel(std::span<const calib::ScalarPair> pairs, const calib::ScalarModel& m) : pairs_(pairs), m_(m) {}
  [[nodiscard]] int parameters() const override { return m_.size(); }
  [[nodiscard]] int components() const override { return 1; }
  [[nodiscard]] std::size_t size() const override { return pairs_.size(); }
  [[nodiscard]] double time(std::size_t i) const override { return pairs_[i].t; }
  [[nodiscard]] bool valid(std::size_t i) const override {
    const calib::ScalarPair& p = pairs_[i];
    bool ok = std::isfinite(p.t) && std::isfinite(p.b_cdsm_nT) && p.b_cdsm_nT > 0.0 && std::isfinite(p.db_cdsm_dt) &&
              std::isfinite(p.dt_sensor_degC);
    for (double f : p.f_nT) ok = ok && std::isfinite(f);
    for (double h : p.hk) ok = ok && std::isfinite(h);
    return ok;
  }
  void evaluate(std::size_t i, const double* x, double* r, double* J) const override {
    const auto p = static_cast<std::size_t>(m_.size());
    if (x_.size() != p || !std::equal(x_.begin(), x_.end(), x)) {
      x_.assign(x, x + p);
      q_ = m_.prepare(x_.data());
    }
    *r = m_.residual(q_, pairs_[i], J);
  }

 private:
  std::span<const calib::ScalarPair> pairs_;
  const calib::ScalarModel& m_;
  mutable std::vector<double> x_;
  mutable calib::ScalarModel::Prepared q_{};
};

}  // namespace

namespace {
// Internal → reported units: angles in degrees.
Eigen::VectorXd reported_units(int p) {
  Eigen::VectorXd unit = Eigen::VectorXd::Ones(p);
  for (int i = 6; i < 9; ++i) unit[i] = 1.0 / kDeg;
  return unit;
}
}  // namespace

calib::ScalarParameters ScalarSplineResult::parameters_at(double t) const {
  return calib::ScalarModel(options).unpack(fit.at(t));
}

calib::ScalarResult ScalarSplineResult::at(double t) const {
  const calib::ScalarModel m(options);
  const int p = m.size();
  calib::ScalarResult r;
  r.names = names;
  r.usable = fit.usable;
  r.converged = fit.converged;
  r.reason = fit.reason;
  if (!fit.usable) return r;
  r.parameters = m.unpack(fit.at(t));
  const Eigen::VectorXd unit = reported_units(p);
  const Eigen::MatrixXd cov = unit.asDiagonal() * fit.covariance_at(t) * unit.asDiagonal();
  r.covariance = cov;
  const Eigen::VectorXd sd = cov.diagonal().cwiseMax(0.0).cwiseSqrt();
  Eigen::VectorXd inv = sd;
  for (Eigen::Index i = 0; i < inv.size(); ++i) inv[i] = sd[i] > 0.0 ? 1.0 / sd[i] : 0.0;
  r.correlation = inv.asDiagonal() * cov * inv.asDiagonal();
  r.sigma = m.unpack(sd.cwiseQuotient(unit));  // unpack takes internal units
  r.condition = fit.condition;
  r.robust_sigma_nT = fit.robust_sigma;
  return r;
}

PairColumns pair_columns(const dataset::Dataset& d, const auxdata::Preflight& pre, const std::vector<calib::DayResult>& daily,
                         const calib::DailyOptions& o) {
  PairColumns cols(o.scalar);
  std::size_t total = 0;
  for (const auto& r : daily) total += r.pairing.paired;
  cols.reserve(total);
  for (const auto& r : daily) {
    calib::PairingStats st;
    const double t0 = dataset::day_start_tai(r.day_mjd2000), t1 = dataset::day_start_tai(r.day_mjd2000 + 1.0);
    for (const auto& p : calib::pair_scalar(d, pre, t0, t1, o.scalar.hk_coupling, o.pairing, st)) cols.append(p);
  }
  return cols;
}

ScalarSplineResult calibrate_scalar_spline(const PairColumns& pairs, double t_begin, double t_end,
                                           const ScalarSplineOptions& o) {
  ScalarSplineResult res;
  res.options = pairs.options();
  const calib::ScalarModel model(res.options);
  res.names = model.names();
  SplineFitOptions fo;
  fo.huber_k = o.scalar.huber_k;
  fo.gross_sigma = o.scalar.gross_sigma;
  fo.threads = o.threads;
  fo.max_outer = o.max_outer;
  fo.max_solver_iterations = o.max_solver_iterations;
  fo.chunk_items = o.chunk_pairs;
  fo.min_items_per_interval = o.min_pairs_per_interval;
  fo.min_items = o.scalar.min_pairs;
  fo.max_condition = o.scalar.max_condition;
  fo.initial = model.initial();  // nominal: the pre-flight file has done the rest
  const ScalarSplineModel sm(pairs, model);
  res.fit = fit_spline(sm, UniformCubic::over(t_begin, t_end, o.knot_spacing_days * 86400.0), fo);
  return res;
}

namespace {
// A day record of the curve: the daily record's date, pairing and temperatures, the curve at 12:00 UTC.
calib::DayResult day_at_noon(const ScalarSplineResult& s, const calib::DayResult& d) {
  calib::DayResult r;
  r.date = d.date;
  r.day_mjd2000 = d.day_mjd2000;
  r.pairing = d.pairing;
  r.fit = s.at(0.5 * (dataset::day_start_tai(d.day_mjd2000) + dataset::day_start_tai(d.day_mjd2000 + 1.0)));
  r.fit.mean_t_sensor_degC = d.fit.mean_t_sensor_degC;
  r.fit.mean_t_electronics_degC = d.fit.mean_t_electronics_degC;
  return r;
}

// Its statistics from the counts and `ss`, the sum of the squared residuals of its used pairs.
calib::DayResult finish_day(calib::DayResult r, double ss, const ScalarSplineResult& s) {
  r.fit.n_rejected = r.fit.n_rejected_nonfinite + r.fit.n_rejected_outliers;
  r.fit.rms_nT = r.fit.n_used ? std::sqrt(ss / static_cast<double>(r.fit.n_used)) : 0.0;
  r.fit.iterations = s.fit.solver_iterations;
  if (r.fit.usable && r.fit.n_used == 0) {
    r.fit.usable = false;
    r.fit.reason = "no pairs on this day (the spline is interpolated here)";
  }
  return r;
}
}  // namespace

std::vector<calib::DayResult> spline_days(const ScalarSplineResult& s, const PairColumns& pairs,
                                          const std::vector<calib::DayResult>& daily) {
  std::vector<calib::DayResult> out;
  for (const calib::DayResult& d : daily) {
    calib::DayResult r = day_at_noon(s, d);
    const double t0 = dataset::day_start_tai(d.day_mjd2000), t1 = dataset::day_start_tai(d.day_mjd2000 + 1.0);
    const std::size_t lo = pairs.lower_index(t0), hi = pairs.lower_index(t1);
    double ss = 0.0;
    const double hc = s.options.huber_k * s.fit.robust_sigma;
    for (std::size_t i = lo; i < hi && i < s.fit.rejected.size(); ++i) {
      ++r.fit.n_pairs;
      if (s.fit.rejected[i] == 1) {
        ++r.fit.n_rejected_nonfinite;
      } else if (s.fit.rejected[i] == 2) {
        ++r.fit.n_rejected_outliers;
      } else {
        const double v = s.fit.residual[i];
        ss += v * v;
        ++r.fit.n_used;
        r.fit.n_downweighted += std::abs(v) > hc;
      }
    }
    out.push_back(finish_day(std::move(r), ss, s));
  }
  return out;
}

std::vector<LinearizedBin> linearize_pairs(std::span<const calib::ScalarPair> pairs, const calib::ScalarParameters& at,
                                           double t_begin, double t_end, const calib::ScalarOptions& o, double bin_seconds) {
  const calib::ScalarModel model(o);
  Eigen::VectorXd x0 = model.pack(at);
  if (!x0.allFinite()) x0 = model.initial();
  LinearizeOptions lo;
  lo.huber_k = o.huber_k;
  lo.gross_sigma = o.gross_sigma;
  lo.bin_seconds = bin_seconds;
  const ScalarSpanModel sm(pairs, model);
  std::vector<LinearizedBin> bins = linearize(sm, x0, t_begin, t_end, lo);
  for (const calib::ScalarPair& p : pairs)
    if (p.b_cdsm_nT > 0.0) note_magnitude(bins, p.t, p.b_cdsm_nT);
  return bins;
}

double scalar_linearization_bound_nT(const LinearizedBin& b, const SplineFit& fit) {
  if (b.used == 0 || !(b.magnitude_min > 0.0)) return 0.0;
  const Eigen::VectorXd d = max_departure(b, fit);
  const double db2 = d.head<3>().squaredNorm(), ds2 = d.segment<3>(3).squaredNorm(), du2 = d.segment<3>(6).squaredNorm();
  return db2 / b.magnitude_min + 2.0 * b.magnitude_max * (ds2 + du2);
}

ScalarSplineResult calibrate_scalar_spline(const std::vector<const LinearizedBin*>& bins, double t_begin, double t_end,
                                           const ScalarSplineOptions& o) {
  ScalarSplineResult res;
  res.options = o.scalar;
  res.from_bins = true;
  const calib::ScalarModel model(res.options);
  res.names = model.names();
  if (bins.empty()) {
    res.fit.reason = "no data";
    return res;
  }
  LinearizedFitOptions fo;
  fo.min_items_per_interval = o.min_pairs_per_interval;
  fo.min_items = o.scalar.min_pairs;
  fo.max_condition = o.scalar.max_condition;
  const UniformCubic grid = UniformCubic::over_bins(t_begin, t_end, o.knot_spacing_days * 86400.0, bins.front()->length);
  res.fit = fit_linearized(bins, grid, fo);
  if (res.fit.usable) {
    double bound = 0.0;
    for (const LinearizedBin* b : bins) bound = std::max(bound, scalar_linearization_bound_nT(*b, res.fit));
    res.linearization_bound_nT = bound;
  }
  return res;
}

std::vector<calib::DayResult> spline_days(const ScalarSplineResult& s,
                                          const std::vector<std::vector<const LinearizedBin*>>& day_bins,
                                          const std::vector<calib::DayResult>& daily) {
  if (day_bins.size() != daily.size()) throw std::invalid_argument("spline_days: one list of bins per day");
  std::vector<calib::DayResult> out;
  for (std::size_t k = 0; k < daily.size(); ++k) {
    const calib::DayResult& d = daily[k];
    calib::DayResult r = day_at_noon(s, d);
    double ss = 0.0;
    for (const LinearizedBin* b : day_bins[k]) {
      r.fit.n_pairs += b->items;
      r.fit.n_rejected_nonfinite += b->rejected_invalid;
      r.fit.n_rejected_outliers += b->rejected_outliers;
      r.fit.n_used += b->used;
      r.fit.n_downweighted += b->downweighted;
      if (s.fit.usable) ss += sum_squares_at(*b, s.fit);
    }
    out.push_back(finish_day(std::move(r), ss, s));
  }
  return out;
}

nlohmann::json spline_json(const ScalarSplineResult& s, const std::vector<calib::DayResult>& days,
                           double knot_spacing_days_requested) {
  nlohmann::json j = fit_json(s.fit, s.names, reported_units(static_cast<int>(s.names.size())));
  j["knot_spacing_days_requested"] = knot_spacing_days_requested;
  j["residual_unit"] = "nT";
  if (s.from_bins) {
    j["solver"] = "linear least squares of the days' data linearized at their daily fits, Huber weights of those fits";
    j["linearization_bound_nT"] = s.linearization_bound_nT;
  }
  j["options"] = {{"time_shift", s.options.time_shift}, {"hk_coupling", s.options.hk_coupling},
                  {"temperature_terms", s.options.temperature_terms}, {"huber_k", s.options.huber_k}};
  nlohmann::json dj = nlohmann::json::array();
  for (const auto& d : days) dj.push_back(calib::day_json(d, s.options));
  j["days"] = dj;
  return j;
}

ScalarSplineResult read_spline_json(const nlohmann::json& j) {
  ScalarSplineResult s;
  try {
    const auto& op = j.at("options");
    s.options.time_shift = op.at("time_shift").get<bool>();
    s.options.hk_coupling = op.at("hk_coupling").get<bool>();
    s.options.temperature_terms = op.at("temperature_terms").get<bool>();
    s.options.huber_k = op.at("huber_k").get<double>();
    const calib::ScalarModel m(s.options);
    s.names = m.names();
    s.fit = read_fit_json(j, s.names, reported_units(m.size()));
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string("scalar spline: ") + e.what());
  }
  return s;
}

}  // namespace fgmcal::spline
