// The scalar calibration as B-splines in time (see scalar_spline.hpp); the
// fit itself is fit_spline (fit.hpp).
#include "fgmcal/spline/scalar_spline.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/dataset/dataset.hpp"

namespace fgmcal::spline {
namespace {
constexpr double kDeg = frames::kDegToRad;
}

void PairColumns::reserve(std::size_t n) {
  t_.reserve(n);
  b_.reserve(n);
  f_.reserve(n);
  if (o_.time_shift) db_.reserve(n);
  if (o_.temperature_terms) dT_.reserve(n);
  if (o_.hk_coupling) hk_.reserve(n);
}

void PairColumns::append(const calib::ScalarPair& p) {
  if (!t_.empty() && p.t < t_.back()) throw std::invalid_argument("spline pairs: times must not decrease");
  t_.push_back(p.t);
  b_.push_back(p.b_cdsm_nT);
  f_.push_back(p.f_nT);
  if (o_.time_shift) db_.push_back(p.db_cdsm_dt);
  if (o_.temperature_terms) dT_.push_back(p.dt_sensor_degC);
  if (o_.hk_coupling) hk_.push_back(p.hk);
}

calib::ScalarPair PairColumns::pair(std::size_t i) const {
  calib::ScalarPair p;
  p.t = t_[i];
  p.b_cdsm_nT = b_[i];
  p.f_nT = f_[i];
  if (o_.time_shift) p.db_cdsm_dt = db_[i];
  if (o_.temperature_terms) p.dt_sensor_degC = dT_[i];
  if (o_.hk_coupling) p.hk = hk_[i];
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

}  // namespace

calib::ScalarParameters ScalarSplineResult::parameters_at(double t) const {
  const calib::ScalarModel m(options);
  const BasisAt b = grid.at(t);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(m.size());
  for (int c = 0; c < 4; ++c) x += b.w[c] * coefficients.row(b.first + c).transpose();
  return m.unpack(x);
}

calib::ScalarResult ScalarSplineResult::at(double t) const {
  const calib::ScalarModel m(options);
  const int p = m.size();
  const BasisAt b = grid.at(t);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(p);
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(p, p);
  for (int c = 0; c < 4; ++c) {
    x += b.w[c] * coefficients.row(b.first + c).transpose();
    for (int d = 0; d < 4; ++d)
      cov += b.w[c] * b.w[d] * covariance.block((b.first + c) * p, (b.first + d) * p, p, p);
  }
  calib::ScalarResult r;
  r.names = names;
  r.usable = usable;
  r.converged = converged;
  r.reason = reason;
  r.parameters = m.unpack(x);
  Eigen::VectorXd unit = Eigen::VectorXd::Ones(p);
  for (int i = 6; i < 9; ++i) unit[i] = 1.0 / kDeg;
  cov = unit.asDiagonal() * cov * unit.asDiagonal();
  r.covariance = cov;
  const Eigen::VectorXd sd = cov.diagonal().cwiseMax(0.0).cwiseSqrt();
  Eigen::VectorXd inv = sd;
  for (Eigen::Index i = 0; i < inv.size(); ++i) inv[i] = sd[i] > 0.0 ? 1.0 / sd[i] : 0.0;
  r.correlation = inv.asDiagonal() * cov * inv.asDiagonal();
  Eigen::VectorXd sd_internal = sd;
  for (int i = 6; i < 9; ++i) sd_internal[i] = sd[i] * kDeg;
  r.sigma = m.unpack(sd_internal);
  r.condition = condition;
  r.robust_sigma_nT = robust_sigma_nT;
  return r;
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
  SplineFit f = fit_spline(sm, UniformCubic::over(t_begin, t_end, o.knot_spacing_days * 86400.0), fo);
  res.grid = f.grid;
  res.coefficients = std::move(f.coefficients);
  res.covariance = std::move(f.covariance);
  res.usable = f.usable;
  res.converged = f.converged;
  res.reason = f.reason;
  res.outer_iterations = f.outer_iterations;
  res.solver_iterations = f.solver_iterations;
  res.n_pairs = f.n_items;
  res.n_used = f.n_used;
  res.n_rejected_nonfinite = f.n_rejected_invalid;
  res.n_rejected_outliers = f.n_rejected_outliers;
  res.n_downweighted = f.n_downweighted;
  res.rms_nT = f.rms;
  res.robust_sigma_nT = f.robust_sigma;
  res.condition = f.condition;
  res.solve_seconds = f.solve_seconds;
  res.residual_nT = std::move(f.residual);
  res.rejected = std::move(f.rejected);
  return res;
}

std::vector<calib::DayResult> spline_days(const ScalarSplineResult& s, const PairColumns& pairs,
                                          const std::vector<calib::DayResult>& daily) {
  std::vector<calib::DayResult> out;
  const auto& t = pairs.times();
  for (const calib::DayResult& d : daily) {
    calib::DayResult r;
    r.date = d.date;
    r.day_mjd2000 = d.day_mjd2000;
    r.pairing = d.pairing;
    const double t0 = dataset::day_start_tai(d.day_mjd2000), t1 = dataset::day_start_tai(d.day_mjd2000 + 1.0);
    r.fit = s.at(0.5 * (t0 + t1));
    r.fit.mean_t_sensor_degC = d.fit.mean_t_sensor_degC;
    r.fit.mean_t_electronics_degC = d.fit.mean_t_electronics_degC;
    const auto lo = static_cast<std::size_t>(std::lower_bound(t.begin(), t.end(), t0) - t.begin());
    const auto hi = static_cast<std::size_t>(std::lower_bound(t.begin(), t.end(), t1) - t.begin());
    double ss = 0.0;
    const double hc = s.options.huber_k * s.robust_sigma_nT;
    for (std::size_t i = lo; i < hi && i < s.rejected.size(); ++i) {
      ++r.fit.n_pairs;
      if (s.rejected[i] == 1) {
        ++r.fit.n_rejected_nonfinite;
      } else if (s.rejected[i] == 2) {
        ++r.fit.n_rejected_outliers;
      } else {
        const double v = s.residual_nT[i];
        ss += v * v;
        ++r.fit.n_used;
        r.fit.n_downweighted += std::abs(v) > hc;
      }
    }
    r.fit.n_rejected = r.fit.n_rejected_nonfinite + r.fit.n_rejected_outliers;
    r.fit.rms_nT = r.fit.n_used ? std::sqrt(ss / static_cast<double>(r.fit.n_used)) : 0.0;
    r.fit.iterations = s.solver_iterations;
    if (r.fit.usable && r.fit.n_used == 0) {
      r.fit.usable = false;
      r.fit.reason = "no pairs on this day (the spline is interpolated here)";
    }
    out.push_back(std::move(r));
  }
  return out;
}

namespace {
nlohmann::json matrix_json(const Eigen::MatrixXd& m) {
  nlohmann::json a = nlohmann::json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index k = 0; k < m.cols(); ++k) row.push_back(m(i, k));
    a.push_back(row);
  }
  return a;
}
Eigen::MatrixXd matrix_from(const nlohmann::json& a, Eigen::Index rows, Eigen::Index cols, const char* what) {
  if (!a.is_array() || static_cast<Eigen::Index>(a.size()) != rows)
    throw std::runtime_error(std::string(what) + ": expected " + std::to_string(rows) + " rows");
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < rows; ++i) {
    const auto& row = a[static_cast<std::size_t>(i)];
    if (!row.is_array() || static_cast<Eigen::Index>(row.size()) != cols)
      throw std::runtime_error(std::string(what) + ": row " + std::to_string(i) + " needs " + std::to_string(cols) +
                               " values");
    for (Eigen::Index k = 0; k < cols; ++k) m(i, k) = row[static_cast<std::size_t>(k)].get<double>();
  }
  return m;
}
}  // namespace

nlohmann::json spline_json(const ScalarSplineResult& s, const std::vector<calib::DayResult>& days,
                           double knot_spacing_days_requested) {
  nlohmann::json j;
  j["model"] = "uniform cubic B-spline per parameter";
  j["knot_spacing_days_requested"] = knot_spacing_days_requested;
  j["knot_spacing_days"] = s.grid.spacing() / 86400.0;
  j["intervals"] = s.grid.intervals();
  j["t0_tai_s"] = s.grid.t0();
  j["spacing_s"] = s.grid.spacing();
  nlohmann::json knots = nlohmann::json::array();
  for (int i = 0; i <= s.grid.intervals(); ++i)
    knots.push_back(time::TaiTime::from_seconds(0, s.grid.knot(i)).iso_utc(0));
  j["knots_utc"] = knots;
  j["options"] = {{"time_shift", s.options.time_shift}, {"hk_coupling", s.options.hk_coupling},
                  {"temperature_terms", s.options.temperature_terms}, {"huber_k", s.options.huber_k}};
  j["usable"] = s.usable;
  j["converged"] = s.converged;
  if (!s.usable) j["reason"] = s.reason;
  j["outer_iterations"] = s.outer_iterations;
  j["solver_iterations"] = s.solver_iterations;
  j["solver"] = "Ceres Levenberg-Marquardt, sparse normal Cholesky, one compressed residual block per chunk of pairs";
  j["n_pairs"] = s.n_pairs;
  j["n_used"] = s.n_used;
  j["n_rejected_nonfinite"] = s.n_rejected_nonfinite;
  j["n_rejected_outliers"] = s.n_rejected_outliers;
  j["n_downweighted"] = s.n_downweighted;
  j["rms_nT"] = s.rms_nT;
  j["robust_sigma_nT"] = s.robust_sigma_nT;
  j["condition"] = s.condition;
  j["solve_seconds"] = s.solve_seconds;
  // Reported units: nT, 1, deg for the angles, as in the day records.
  const int p = static_cast<int>(s.names.size());
  Eigen::VectorXd unit = Eigen::VectorXd::Ones(p);
  for (int i = 6; i < 9 && i < p; ++i) unit[i] = 1.0 / kDeg;
  j["parameter_names"] = s.names;
  j["coefficients"] = matrix_json(s.coefficients * unit.asDiagonal());
  j["covariance_method"] = "Huber sandwich m/(m-q) A'^-1 B A'^-1 over all coefficients";
  nlohmann::json blocks = nlohmann::json::array();
  if (s.covariance.rows() == static_cast<Eigen::Index>(p) * s.grid.coefficients()) {
    for (int a = 0; a < s.grid.coefficients(); ++a) {
      for (int b = a; b < std::min(a + 4, s.grid.coefficients()); ++b) {
        const Eigen::MatrixXd blk = unit.asDiagonal() * s.covariance.block(a * p, b * p, p, p) * unit.asDiagonal();
        blocks.push_back({{"i", a}, {"j", b}, {"matrix", matrix_json(blk)}});
      }
    }
  }
  j["covariance_blocks"] = blocks;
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
    const int p = m.size();
    s.names = m.names();
    if (j.at("parameter_names").get<std::vector<std::string>>() != s.names)
      throw std::runtime_error("parameter_names do not match the options");
    s.grid = UniformCubic(j.at("t0_tai_s").get<double>(), j.at("spacing_s").get<double>(), j.at("intervals").get<int>());
    const int nc = s.grid.coefficients();
    Eigen::VectorXd unit = Eigen::VectorXd::Ones(p);
    for (int i = 6; i < 9; ++i) unit[i] = kDeg;
    s.coefficients = matrix_from(j.at("coefficients"), nc, p, "coefficients") * unit.asDiagonal();
    s.covariance = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(nc) * p, static_cast<Eigen::Index>(nc) * p);
    for (const auto& b : j.at("covariance_blocks")) {
      const int a = b.at("i").get<int>(), c = b.at("j").get<int>();
      if (a < 0 || c < a || c >= nc || c - a > 3) throw std::runtime_error("covariance block index out of range");
      const Eigen::MatrixXd blk = unit.asDiagonal() * matrix_from(b.at("matrix"), p, p, "covariance block") * unit.asDiagonal();
      s.covariance.block(a * p, c * p, p, p) = blk;
      s.covariance.block(c * p, a * p, p, p) = blk.transpose();
    }
    s.usable = j.at("usable").get<bool>();
    s.converged = j.at("converged").get<bool>();
    s.reason = j.value("reason", std::string());
    s.robust_sigma_nT = j.at("robust_sigma_nT").get<double>();
    s.rms_nT = j.at("rms_nT").get<double>();
    s.condition = j.at("condition").get<double>();
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string("scalar spline: ") + e.what());
  }
  return s;
}

}  // namespace fgmcal::spline
