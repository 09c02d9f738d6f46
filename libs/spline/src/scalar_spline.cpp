// The scalar calibration as B-splines in time, solved with Ceres (see
// scalar_spline.hpp for the formulation). The only translation unit of the
// scalar spline that includes Ceres.
#include "fgmcal/spline/scalar_spline.hpp"

#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <stdexcept>

#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/parallel.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/dataset/dataset.hpp"
#include "fgmcal/robust/huber.hpp"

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

bool finite_pair(const calib::ScalarPair& p) {
  bool ok = std::isfinite(p.t) && std::isfinite(p.b_cdsm_nT) && p.b_cdsm_nT > 0.0 && std::isfinite(p.db_cdsm_dt) &&
            std::isfinite(p.dt_sensor_degC);
  for (double f : p.f_nT) ok = ok && std::isfinite(f);
  for (double h : p.hk) ok = ok && std::isfinite(h);
  return ok;
}

// What every chunk shares: the data, the model, the grid and the current scale.
struct Shared {
  const PairColumns* pairs = nullptr;
  const calib::ScalarModel* model = nullptr;
  const UniformCubic* grid = nullptr;
  const std::vector<std::uint8_t>* rejected = nullptr;
  double sigma = 1.0, k = 1.5;
};

// Parameters at a pair's time from the four coefficient blocks in force.
inline void blend(const BasisAt& b, const double* const* blocks, int p, Eigen::VectorXd& x) {
  for (int j = 0; j < p; ++j)
    x[j] = b.w[0] * blocks[0][j] + b.w[1] * blocks[1][j] + b.w[2] * blocks[2][j] + b.w[3] * blocks[3][j];
}

// One chunk of pairs [i0, i1) of one knot interval: the compressed Huber residual.
class ChunkCost final : public ceres::CostFunction {
 public:
  ChunkCost(const Shared* s, std::size_t i0, std::size_t i1) : s_(s), i0_(i0), i1_(i1) {
    const int p = s->model->size();
    set_num_residuals(4 * p + 1);
    for (int k = 0; k < 4; ++k) mutable_parameter_block_sizes()->push_back(p);
  }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const int p = s_->model->size(), q = 4 * p;
    const double sigma = s_->sigma, k = s_->k;
    const bool jac = jacobians != nullptr;
    Eigen::VectorXd x(p), g(p), v = Eigen::VectorXd::Zero(q);
    Eigen::MatrixXd N, U;
    constexpr int kRows = 64;
    if (jac) {
      N.setZero(q, q);
      U.resize(q, kRows);
    }
    int filled = 0;
    double cost2 = 0.0;
    for (std::size_t i = i0_; i < i1_; ++i) {
      if ((*s_->rejected)[i] != 0) continue;
      const calib::ScalarPair pr = s_->pairs->pair(i);
      const BasisAt b = s_->grid->at(pr.t);
      blend(b, parameters, p, x);
      const calib::ScalarModel::Prepared prep = s_->model->prepare(x);
      const double u = s_->model->residual(prep, pr, jac ? g.data() : nullptr) / sigma;
      const double au = std::abs(u);
      const bool inside = au <= k;
      cost2 += inside ? u * u : 2.0 * k * au - k * k;
      if (!jac) continue;
      const double w = inside ? 1.0 : k / au;
      const double sw = std::sqrt(w) / sigma;
      for (int c = 0; c < 4; ++c) {
        U.col(filled).segment(c * p, p) = (sw * b.w[c]) * g;
        v.segment(c * p, p) += (w * u / sigma * b.w[c]) * g;
      }
      if (++filled == kRows) {
        N.selfadjointView<Eigen::Lower>().rankUpdate(U);
        filled = 0;
      }
    }
    if (!jac) {
      if (residuals) {
        std::fill(residuals, residuals + q, 0.0);
        residuals[q] = std::sqrt(cost2);
      }
      return true;
    }
    if (filled > 0) N.selfadjointView<Eigen::Lower>().rankUpdate(U.leftCols(filled));
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(N);
    if (es.info() != Eigen::Success) return false;
    const Eigen::VectorXd& lam = es.eigenvalues();
    const Eigen::MatrixXd& V = es.eigenvectors();
    const double tol = std::max(lam.maxCoeff(), 0.0) * 1e-13;
    Eigen::VectorXd e = Eigen::VectorXd::Zero(q);
    Eigen::MatrixXd Jc = Eigen::MatrixXd::Zero(q + 1, q);  // row-major is what Ceres wants; copied below
    for (int r = 0; r < q; ++r) {
      if (!(lam[r] > tol)) continue;
      const double sl = std::sqrt(lam[r]);
      e[r] = V.col(r).dot(v) / sl;
      Jc.row(r) = sl * V.col(r).transpose();
    }
    if (residuals) {
      for (int r = 0; r < q; ++r) residuals[r] = e[r];
      residuals[q] = std::sqrt(std::max(0.0, cost2 - e.squaredNorm()));
    }
    for (int c = 0; c < 4; ++c) {
      if (!jacobians[c]) continue;
      for (int r = 0; r <= q; ++r)
        for (int j = 0; j < p; ++j) jacobians[c][r * p + j] = Jc(r, c * p + j);
    }
    return true;
  }

 private:
  const Shared* s_;
  std::size_t i0_, i1_;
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
  const auto started = std::chrono::steady_clock::now();
  ScalarSplineResult res;
  res.options = pairs.options();
  const calib::ScalarModel model(res.options);
  const int p = model.size();
  res.names = model.names();
  res.grid = UniformCubic::over(t_begin, t_end, o.knot_spacing_days * 86400.0);
  const UniformCubic& grid = res.grid;
  const int ncoef = grid.coefficients(), nint = grid.intervals();
  const std::size_t n = pairs.size();
  res.n_pairs = n;
  res.coefficients.resize(ncoef, p);
  res.rejected.assign(n, 0);
  res.residual_nT.assign(n, std::nanf(""));
  auto unusable = [&](std::string why) {
    res.usable = false;
    res.reason = std::move(why);
    res.solve_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    return res;
  };

  // Non-finite pairs and pairs outside the period are out before anything else.
  std::vector<std::size_t> per_interval(static_cast<std::size_t>(nint), 0);
  for (std::size_t i = 0; i < n; ++i) {
    const calib::ScalarPair pr = pairs.pair(i);
    if (!finite_pair(pr) || pr.t < t_begin || pr.t >= t_end) {
      res.rejected[i] = 1;
      ++res.n_rejected_nonfinite;
    } else {
      ++per_interval[static_cast<std::size_t>(grid.interval(pr.t))];
    }
  }
  for (int i = 0; i < nint; ++i) {
    if (per_interval[static_cast<std::size_t>(i)] < o.min_pairs_per_interval) {
      return unusable("knot interval " + std::to_string(i) + " (from " + dataset::utc_date(grid.knot(i)) + ") holds " +
                      std::to_string(per_interval[static_cast<std::size_t>(i)]) +
                      " pairs: too few to determine its coefficients (choose larger knot spacing)");
    }
  }

  // Chunks: consecutive pairs of one interval, at most chunk_pairs each.
  std::vector<std::pair<std::size_t, std::size_t>> chunks;
  {
    std::size_t i = 0;
    while (i < n) {
      const int iv = grid.interval(pairs.t(i));
      std::size_t j = i;
      while (j < n && j - i < o.chunk_pairs && grid.interval(pairs.t(j)) == iv) ++j;
      chunks.emplace_back(i, j);
      i = j;
    }
  }

  // Start: every coefficient at the nominal parameters (a constant spline).
  const Eigen::VectorXd x0 = model.initial();
  for (int c = 0; c < ncoef; ++c) res.coefficients.row(c) = x0.transpose();
  std::vector<Eigen::VectorXd> blocks(static_cast<std::size_t>(ncoef), x0);

  // Residuals of the used pairs at the current coefficients (for the scale).
  std::vector<double> r_used;
  auto residual_pass = [&]() {
    parallel::for_each_index(chunks.size(), o.threads, [&](std::size_t ci) {
      Eigen::VectorXd x(p);
      for (std::size_t i = chunks[ci].first; i < chunks[ci].second; ++i) {
        if (res.rejected[i] == 1) continue;
        const calib::ScalarPair pr = pairs.pair(i);
        const BasisAt b = grid.at(pr.t);
        const double* bl[4] = {blocks[b.first].data(), blocks[b.first + 1].data(), blocks[b.first + 2].data(),
                               blocks[b.first + 3].data()};
        blend(b, bl, p, x);
        res.residual_nT[i] = static_cast<float>(model.residual(model.prepare(x), pr, nullptr));
      }
    });
    r_used.clear();
    for (std::size_t i = 0; i < n; ++i)
      if (res.rejected[i] == 0) r_used.push_back(res.residual_nT[i]);
  };
  std::vector<double> scratch;
  residual_pass();
  if (r_used.size() < std::max<std::size_t>(o.scalar.min_pairs, static_cast<std::size_t>(10 * p * ncoef)))
    return unusable("too few pairs (" + std::to_string(r_used.size()) + ")");
  Shared sh;
  sh.pairs = &pairs;
  sh.model = &model;
  sh.grid = &grid;
  sh.rejected = &res.rejected;
  sh.k = o.scalar.huber_k;
  sh.sigma = std::max(robust::mad_sigma(r_used, scratch), 1e-6);

  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  for (auto& bl : blocks) problem.AddParameterBlock(bl.data(), p);
  for (const auto& [i0, i1] : chunks) {
    const int first = grid.interval(pairs.t(i0));
    problem.AddResidualBlock(new ChunkCost(&sh, i0, i1), nullptr, blocks[first].data(), blocks[first + 1].data(),
                             blocks[first + 2].data(), blocks[first + 3].data());
  }
  ceres::Solver::Options so;
  so.minimizer_type = ceres::TRUST_REGION;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  so.num_threads = static_cast<int>(parallel::thread_count(o.threads, chunks.size()));
  so.max_num_iterations = o.max_solver_iterations;
  so.function_tolerance = 1e-12;
  so.parameter_tolerance = 1e-12;
  so.gradient_tolerance = 1e-14;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;

  bool solver_ok = true;
  for (int outer = 0; outer < o.max_outer; ++outer) {
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    ++res.outer_iterations;
    res.solver_iterations += static_cast<int>(summary.iterations.size());
    if (!summary.IsSolutionUsable()) {
      solver_ok = false;
      res.reason = "solver: " + summary.message;
      break;
    }
    residual_pass();
    double s_new = std::max(robust::mad_sigma(r_used, scratch), 1e-6);
    if (outer == 0) {
      // Gross outliers out (residuals about their median), then the scale again.
      scratch.assign(r_used.begin(), r_used.end());
      const double med = robust::median_inplace(scratch);
      for (std::size_t i = 0; i < n; ++i) {
        if (res.rejected[i] == 0 && std::abs(res.residual_nT[i] - med) > o.scalar.gross_sigma * s_new) {
          res.rejected[i] = 2;
          ++res.n_rejected_outliers;
        }
      }
      residual_pass();
      s_new = std::max(robust::mad_sigma(r_used, scratch), 1e-6);
    }
    const bool settled = outer > 0 && std::abs(s_new / sh.sigma - 1.0) < 1e-3;
    sh.sigma = s_new;
    if (settled && summary.termination_type == ceres::CONVERGENCE) {
      res.converged = true;
      break;
    }
  }
  for (int c = 0; c < ncoef; ++c) res.coefficients.row(c) = blocks[static_cast<std::size_t>(c)].transpose();
  if (!solver_ok) return unusable(res.reason);

  // Statistics and the sandwich covariance at the solution, threshold c = k·σ.
  const double sigma = sh.sigma, hc = o.scalar.huber_k * sigma;
  res.robust_sigma_nT = sigma;
  const int q = p * ncoef;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(q, q), Ap = A, B = A;
  std::mutex m;
  double ss = 0.0;
  std::size_t used = 0, down = 0;
  parallel::for_each_index(chunks.size(), o.threads, [&](std::size_t ci) {
    const auto [i0, i1] = chunks[ci];
    const int first = grid.interval(pairs.t(i0));
    Eigen::MatrixXd la = Eigen::MatrixXd::Zero(4 * p, 4 * p), lap = la, lb = la;
    Eigen::VectorXd x(p), g(p), a(4 * p);
    double lss = 0.0;
    std::size_t lused = 0, ldown = 0;
    const double* bl[4] = {blocks[first].data(), blocks[first + 1].data(), blocks[first + 2].data(),
                           blocks[first + 3].data()};
    for (std::size_t i = i0; i < i1; ++i) {
      if (res.rejected[i] != 0) continue;
      const calib::ScalarPair pr = pairs.pair(i);
      const BasisAt b = grid.at(pr.t);
      blend(b, bl, p, x);
      const double r = model.residual(model.prepare(x), pr, g.data());
      for (int c = 0; c < 4; ++c) a.segment(c * p, p) = b.w[c] * g;
      const bool inside = std::abs(r) <= hc;
      const double w = inside ? 1.0 : hc / std::abs(r);
      la.selfadjointView<Eigen::Lower>().rankUpdate(a, w);
      if (inside) lap.selfadjointView<Eigen::Lower>().rankUpdate(a, 1.0);
      lb.selfadjointView<Eigen::Lower>().rankUpdate(a, inside ? r * r : hc * hc);
      lss += r * r;
      ++lused;
      ldown += !inside;
    }
    std::lock_guard<std::mutex> lock(m);
    A.block(first * p, first * p, 4 * p, 4 * p) += la.selfadjointView<Eigen::Lower>().toDenseMatrix();
    Ap.block(first * p, first * p, 4 * p, 4 * p) += lap.selfadjointView<Eigen::Lower>().toDenseMatrix();
    B.block(first * p, first * p, 4 * p, 4 * p) += lb.selfadjointView<Eigen::Lower>().toDenseMatrix();
    ss += lss;
    used += lused;
    down += ldown;
  });
  res.n_used = used;
  res.n_downweighted = down;
  res.rms_nT = std::sqrt(ss / static_cast<double>(std::max<std::size_t>(used, 1)));
  {
    const Eigen::VectorXd d = A.diagonal().cwiseSqrt().cwiseInverse();
    const Eigen::MatrixXd As = d.asDiagonal() * A * d.asDiagonal();
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(As, Eigen::EigenvaluesOnly);
    const double lmin = es.eigenvalues().minCoeff(), lmax = es.eigenvalues().maxCoeff();
    res.condition = lmin > 0.0 ? lmax / lmin : std::numeric_limits<double>::infinity();
  }
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(Ap);
  const Eigen::MatrixXd Ai = ldlt.solve(Eigen::MatrixXd::Identity(q, q));
  const double mu = static_cast<double>(used);
  res.covariance = (mu / (mu - q)) * Ai * B * Ai;
  res.solve_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();

  if (!res.coefficients.allFinite() || !res.covariance.allFinite()) return unusable("non-finite solution");
  if (!res.converged) {
    return unusable("did not converge in " + std::to_string(o.max_outer) + " robust-scale iterations");
  }
  if (res.condition > o.scalar.max_condition) {
    return unusable("ill-conditioned (condition " + std::to_string(res.condition) + "): poor attitude coverage");
  }
  res.usable = true;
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
