// The spline fit with Ceres (see fit.hpp for the formulation): the only
// translation unit of the project that includes Ceres.
#include "fgmcal/spline/fit.hpp"

#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>

#include "fgmcal/core/parallel.hpp"
#include "fgmcal/dataset/dataset.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/robust/huber.hpp"
#include "reasons.hpp"

namespace fgmcal::spline {
namespace {

// What every chunk shares: the model, the grid, the rejections and the current scale.
struct Shared {
  const SplineModel* model = nullptr;
  const UniformCubic* grid = nullptr;
  const std::vector<std::uint8_t>* rejected = nullptr;
  double sigma = 1.0, k = 1.5;
};

// Parameters at an item's time from the four coefficient blocks in force.
inline void blend(const BasisAt& b, const double* const* blocks, int p, double* x) {
  for (int j = 0; j < p; ++j)
    x[j] = b.w[0] * blocks[0][j] + b.w[1] * blocks[1][j] + b.w[2] * blocks[2][j] + b.w[3] * blocks[3][j];
}

// One chunk of items [i0, i1) of one knot interval: the compressed Huber residual.
class ChunkCost final : public ceres::CostFunction {
 public:
  ChunkCost(const Shared* s, std::size_t i0, std::size_t i1) : s_(s), i0_(i0), i1_(i1) {
    const int p = s->model->parameters();
    set_num_residuals(4 * p + 1);
    for (int k = 0; k < 4; ++k) mutable_parameter_block_sizes()->push_back(p);
  }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    // A model that reads its items from a file may throw (an I/O error); Ceres then rejects the step.
    try {
      return evaluate(parameters, residuals, jacobians);
    } catch (const std::exception&) {
      return false;
    }
  }

 private:
  bool evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
    const SplineModel& model = *s_->model;
    const int p = model.parameters(), m = model.components(), q = 4 * p;
    const double sigma = s_->sigma, k = s_->k;
    const bool jac = jacobians != nullptr;
    Eigen::VectorXd x(p), r(m), v = Eigen::VectorXd::Zero(q);
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J(m, p);
    Eigen::MatrixXd N, U;
    constexpr int kCols = 64;
    if (jac) {
      N.setZero(q, q);
      U.resize(q, kCols);
    }
    int filled = 0;
    double cost2 = 0.0;
    for (std::size_t i = i0_; i < i1_; ++i) {
      if ((*s_->rejected)[i] != 0) continue;
      const BasisAt b = s_->grid->at(model.time(i));
      blend(b, parameters, p, x.data());
      model.evaluate(i, x.data(), r.data(), jac ? J.data() : nullptr);
      for (int c = 0; c < m; ++c) {
        const double u = r[c] / sigma, au = std::abs(u);
        const bool inside = au <= k;
        cost2 += inside ? u * u : 2.0 * k * au - k * k;
        if (!jac) continue;
        const double w = inside ? 1.0 : k / au;
        const double sw = std::sqrt(w) / sigma, wu = w * u / sigma;
        const double* jr = J.data() + c * p;
        double* col = U.col(filled).data();
        double* vv = v.data();
        for (int d = 0; d < 4; ++d) {
          const double fa = sw * b.w[d], fv = wu * b.w[d];
          for (int j = 0; j < p; ++j) {
            col[d * p + j] = fa * jr[j];
            vv[d * p + j] += fv * jr[j];
          }
        }
        if (++filled == kCols) {
          N.selfadjointView<Eigen::Lower>().rankUpdate(U);
          filled = 0;
        }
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
    // Eigen-decomposition of the Jacobi-scaled N = D⁻¹ Ns D⁻¹ (parameters of very different scales,
    // basis weights nearly collinear over a short chunk): Ns = V Λ Vᵀ, so Jc = Λ^{1/2} Vᵀ D⁻¹ and
    // e = Λ^{-1/2} Vᵀ D g give Jcᵀ Jc = N and Jcᵀ e = g.
    N.triangularView<Eigen::StrictlyUpper>() = N.transpose();
    Eigen::VectorXd dsc(q);
    for (int c = 0; c < q; ++c) dsc[c] = N(c, c) > 0.0 ? 1.0 / std::sqrt(N(c, c)) : 0.0;
    const Eigen::MatrixXd Ns = dsc.asDiagonal() * N * dsc.asDiagonal();
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Ns);
    if (es.info() != Eigen::Success) return false;
    const Eigen::VectorXd& lam = es.eigenvalues();
    const Eigen::MatrixXd& V = es.eigenvectors();
    const double tol = std::max(lam.maxCoeff(), 0.0) * 1e-13;
    const Eigen::VectorXd dv = dsc.cwiseProduct(v);
    Eigen::VectorXd e = Eigen::VectorXd::Zero(q);
    Eigen::MatrixXd Jc = Eigen::MatrixXd::Zero(q + 1, q);
    for (int c = 0; c < q; ++c) {
      if (!(lam[c] > tol)) continue;
      const double sl = std::sqrt(lam[c]);
      e[c] = V.col(c).dot(dv) / sl;
      for (int k = 0; k < q; ++k) Jc(c, k) = dsc[k] > 0.0 ? sl * V(k, c) / dsc[k] : 0.0;
    }
    if (residuals) {
      for (int c = 0; c < q; ++c) residuals[c] = e[c];
      residuals[q] = std::sqrt(std::max(0.0, cost2 - e.squaredNorm()));
    }
    for (int d = 0; d < 4; ++d) {
      if (!jacobians[d]) continue;
      for (int row = 0; row <= q; ++row)
        for (int j = 0; j < p; ++j) jacobians[d][row * p + j] = Jc(row, d * p + j);
    }
    return true;
  }

  const Shared* s_;
  std::size_t i0_, i1_;
};

}  // namespace

Eigen::VectorXd SplineFit::at(double t) const {
  const BasisAt b = grid.at(t);
  if (coefficients.rows() < b.first + 4)  // no solution (a fit that is not usable)
    return Eigen::VectorXd::Constant(coefficients.cols(), std::numeric_limits<double>::quiet_NaN());
  Eigen::VectorXd x = Eigen::VectorXd::Zero(coefficients.cols());
  for (int c = 0; c < 4; ++c) x += b.w[c] * coefficients.row(b.first + c).transpose();
  return x;
}

Eigen::MatrixXd SplineFit::covariance_at(double t) const {
  const Eigen::Index p = coefficients.cols();
  const BasisAt b = grid.at(t);
  if (covariance.rows() < (b.first + 4) * p)  // no solution (a fit that is not usable)
    return Eigen::MatrixXd::Constant(p, p, std::numeric_limits<double>::quiet_NaN());
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(p, p);
  for (int c = 0; c < 4; ++c)
    for (int d = 0; d < 4; ++d) cov += b.w[c] * b.w[d] * covariance.block((b.first + c) * p, (b.first + d) * p, p, p);
  return cov;
}

SplineFit fit_spline(const SplineModel& model, const UniformCubic& grid, const SplineFitOptions& o) {
  const auto started = std::chrono::steady_clock::now();
  SplineFit res;
  res.grid = grid;
  const int p = model.parameters(), m = model.components();
  const int ncoef = grid.coefficients(), nint = grid.intervals();
  const std::size_t n = model.size();
  res.n_items = n;
  res.rejected.assign(n, 0);
  res.residual.assign(n * static_cast<std::size_t>(m), std::nanf(""));
  const Eigen::VectorXd x0 = o.initial.size() == p ? o.initial : Eigen::VectorXd::Zero(p);
  res.coefficients = x0.transpose().replicate(ncoef, 1);
  auto unusable = [&](std::string why) {
    res.usable = false;
    res.reason = std::move(why);
    res.solve_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    return res;
  };

  // Invalid items and items outside the period are out before anything else.
  std::vector<std::size_t> per_interval(static_cast<std::size_t>(nint), 0);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = model.time(i);
    if (i > 0 && t < model.time(i - 1)) return unusable("items not in time order at item " + std::to_string(i));
    if (!model.valid(i) || !(t >= grid.t0() && t < grid.t_end())) {
      res.rejected[i] = 1;
      ++res.n_rejected_invalid;
    } else {
      ++per_interval[static_cast<std::size_t>(grid.interval(t))];
    }
  }
  if (std::string why = detail::sparse_interval(grid, per_interval, o.min_items_per_interval); !why.empty())
    return unusable(std::move(why));

  // Chunks: consecutive items of one interval, at most chunk_items each.
  std::vector<std::pair<std::size_t, std::size_t>> chunks;
  for (std::size_t i = 0; i < n;) {
    const int iv = grid.interval(model.time(i));
    std::size_t j = i;
    while (j < n && j - i < o.chunk_items && grid.interval(model.time(j)) == iv) ++j;
    chunks.emplace_back(i, j);
    i = j;
  }
  std::vector<Eigen::VectorXd> blocks(static_cast<std::size_t>(ncoef), x0);
  auto block_ptrs = [&](int first, const double** bl) {
    for (int c = 0; c < 4; ++c) bl[c] = blocks[static_cast<std::size_t>(first + c)].data();
  };

  // Residuals of every valid item at the current coefficients. The scale is taken from those of
  // the used items where they are kept (radix selection: no copy of a window's residuals).
  std::size_t n_used_items = 0;
  auto each_used = [&](auto&& visit) {
    for (std::size_t i = 0; i < n; ++i)
      if (res.rejected[i] == 0)
        for (int c = 0; c < m; ++c) visit(res.residual[i * m + c]);
  };
  auto median_and_scale = [&] { return robust::median_and_mad_sigma(n_used_items * m, each_used); };
  auto residual_pass = [&]() {
    parallel::for_each_index(chunks.size(), o.threads, [&](std::size_t ci) {
      Eigen::VectorXd x(p), r(m);
      const double* bl[4];
      for (std::size_t i = chunks[ci].first; i < chunks[ci].second; ++i) {
        if (res.rejected[i] == 1) continue;
        const BasisAt b = grid.at(model.time(i));
        block_ptrs(b.first, bl);
        blend(b, bl, p, x.data());
        model.evaluate(i, x.data(), r.data(), nullptr);
        for (int c = 0; c < m; ++c) res.residual[i * m + c] = static_cast<float>(r[c]);
      }
    });
    n_used_items = static_cast<std::size_t>(std::count(res.rejected.begin(), res.rejected.end(), std::uint8_t{0}));
  };
  residual_pass();
  if (n_used_items < std::max(o.min_items, static_cast<std::size_t>(10 * p * ncoef)))
    return unusable("too few items (" + std::to_string(n_used_items) + ")");
  Shared sh;
  sh.model = &model;
  sh.grid = &grid;
  sh.rejected = &res.rejected;
  sh.k = o.huber_k;
  sh.sigma = std::max(median_and_scale().second, 1e-9);

  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  for (auto& bl : blocks) problem.AddParameterBlock(bl.data(), p);
  for (const auto& [i0, i1] : chunks) {
    const int first = grid.interval(model.time(i0));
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
  so.function_tolerance = 1e-10;  // relative change of the cost: steps of ~10⁻³ σ on 10⁷ residuals
  so.parameter_tolerance = 1e-12;
  so.gradient_tolerance = 1e-14;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;

  for (int outer = 0; outer < o.max_outer; ++outer) {
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    ++res.outer_iterations;
    res.solver_iterations += static_cast<int>(summary.iterations.size());
    if (!summary.IsSolutionUsable()) {
      for (int c = 0; c < ncoef; ++c) res.coefficients.row(c) = blocks[static_cast<std::size_t>(c)].transpose();
      return unusable("solver: " + summary.message);
    }
    residual_pass();
    const auto [med, scale] = median_and_scale();
    double s_new = std::max(scale, 1e-9);
    if (outer == 0 && std::isfinite(o.gross_sigma)) {
      // Gross outliers out (residuals about their median), then the scale again.
      for (std::size_t i = 0; i < n; ++i) {
        if (res.rejected[i] != 0) continue;
        for (int c = 0; c < m; ++c) {
          if (std::abs(res.residual[i * m + c] - med) > o.gross_sigma * s_new) {
            res.rejected[i] = 2;
            ++res.n_rejected_outliers;
            break;
          }
        }
      }
      residual_pass();
      s_new = std::max(median_and_scale().second, 1e-9);
    }
    const bool settled = outer > 0 && std::abs(s_new / sh.sigma - 1.0) < 1e-3;
    sh.sigma = s_new;
    if (settled && summary.termination_type == ceres::CONVERGENCE) {
      res.converged = true;
      break;
    }
  }
  for (int c = 0; c < ncoef; ++c) res.coefficients.row(c) = blocks[static_cast<std::size_t>(c)].transpose();

  // Statistics and the sandwich covariance at the solution, threshold h = k·σ.
  const double sigma = sh.sigma, h = o.huber_k * sigma;
  res.robust_sigma = sigma;
  const int q = p * ncoef;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(q, q), Ap = A, B = A;
  // Each chunk's sums, added in chunk order afterwards: the same covariance on any number of threads.
  struct ChunkSums {
    Eigen::MatrixXd la, lap, lb;
    double ss = 0.0;
    std::size_t used = 0, down = 0;
  };
  std::vector<ChunkSums> sums(chunks.size());
  parallel::for_each_index(chunks.size(), o.threads, [&](std::size_t ci) {
    const auto [i0, i1] = chunks[ci];
    const int first = grid.interval(model.time(i0));
    Eigen::MatrixXd la = Eigen::MatrixXd::Zero(4 * p, 4 * p), lap = la, lb = la;
    // Columns √w·a, a (inside the threshold only) and |ψ|·a, added 64 at a time.
    constexpr int kCols = 64;
    Eigen::MatrixXd ua(4 * p, kCols), uap(4 * p, kCols), ub(4 * p, kCols);
    int na = 0, nap = 0;
    auto flush = [&] {
      la.selfadjointView<Eigen::Lower>().rankUpdate(ua.leftCols(na));
      lb.selfadjointView<Eigen::Lower>().rankUpdate(ub.leftCols(na));
      lap.selfadjointView<Eigen::Lower>().rankUpdate(uap.leftCols(nap));
      na = nap = 0;
    };
    Eigen::VectorXd x(p), r(m);
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J(m, p);
    double lss = 0.0;
    std::size_t lused = 0, ldown = 0;
    const double* bl[4];
    block_ptrs(first, bl);
    for (std::size_t i = i0; i < i1; ++i) {
      if (res.rejected[i] != 0) continue;
      const BasisAt b = grid.at(model.time(i));
      blend(b, bl, p, x.data());
      model.evaluate(i, x.data(), r.data(), J.data());
      ++lused;
      for (int c = 0; c < m; ++c) {
        const bool inside = std::abs(r[c]) <= h;
        const double sw = inside ? 1.0 : std::sqrt(h / std::abs(r[c])), psi = inside ? std::abs(r[c]) : h;
        for (int d = 0; d < 4; ++d) {
          ua.col(na).segment(d * p, p) = (sw * b.w[d]) * J.row(c).transpose();
          ub.col(na).segment(d * p, p) = (psi * b.w[d]) * J.row(c).transpose();
          if (inside) uap.col(nap).segment(d * p, p) = b.w[d] * J.row(c).transpose();
        }
        nap += inside;
        lss += r[c] * r[c];
        ldown += !inside;
        if (++na == kCols) flush();
      }
    }
    flush();
    sums[ci] = {std::move(la), std::move(lap), std::move(lb), lss, lused, ldown};
  });
  double ss = 0.0;
  std::size_t used = 0, down = 0;
  for (std::size_t ci = 0; ci < chunks.size(); ++ci) {
    const ChunkSums& c = sums[ci];
    const int first = grid.interval(model.time(chunks[ci].first));
    A.block(first * p, first * p, 4 * p, 4 * p) += c.la.selfadjointView<Eigen::Lower>().toDenseMatrix();
    Ap.block(first * p, first * p, 4 * p, 4 * p) += c.lap.selfadjointView<Eigen::Lower>().toDenseMatrix();
    B.block(first * p, first * p, 4 * p, 4 * p) += c.lb.selfadjointView<Eigen::Lower>().toDenseMatrix();
    ss += c.ss;
    used += c.used;
    down += c.down;
  }
  sums.clear();
  res.n_used = used;
  res.n_downweighted = down;
  const double mres = static_cast<double>(used) * m;
  res.rms = std::sqrt(ss / std::max(mres, 1.0));
  {
    const Eigen::VectorXd d = A.diagonal().cwiseSqrt().cwiseInverse();
    const Eigen::MatrixXd As = d.asDiagonal() * A * d.asDiagonal();
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(As, Eigen::EigenvaluesOnly);
    const double lmin = es.eigenvalues().minCoeff(), lmax = es.eigenvalues().maxCoeff();
    res.condition = lmin > 0.0 ? lmax / lmin : std::numeric_limits<double>::infinity();
  }
  const Eigen::MatrixXd Ai = Ap.ldlt().solve(Eigen::MatrixXd::Identity(q, q));
  res.covariance = (mres / (mres - q)) * Ai * B * Ai;
  res.solve_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();

  if (!res.coefficients.allFinite() || !res.covariance.allFinite()) return unusable("non-finite solution");
  if (!res.converged) return unusable("did not converge in " + std::to_string(o.max_outer) + " robust-scale iterations");
  if (res.condition > o.max_condition) return unusable(detail::ill_conditioned(res.condition));
  res.usable = true;
  return res;
}

}  // namespace fgmcal::spline

namespace fgmcal::spline {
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

nlohmann::json fit_json(const SplineFit& f, const std::vector<std::string>& names, const Eigen::VectorXd& unit) {
  nlohmann::json j;
  j["model"] = "uniform cubic B-spline per parameter";
  j["t0_tai_s"] = f.grid.t0();
  j["spacing_s"] = f.grid.spacing();
  j["knot_spacing_days"] = f.grid.spacing() / 86400.0;
  j["intervals"] = f.grid.intervals();
  nlohmann::json knots = nlohmann::json::array();
  for (int i = 0; i <= f.grid.intervals(); ++i) {
    const double k = f.grid.knot(i), w = std::floor(k);
    knots.push_back(time::TaiTime::from_seconds(static_cast<std::int64_t>(w), k - w).iso_utc(0));
  }
  j["knots_utc"] = knots;
  j["usable"] = f.usable;
  j["converged"] = f.converged;
  if (!f.usable) j["reason"] = f.reason;
  j["solver"] = "Ceres Levenberg-Marquardt, sparse normal Cholesky, one compressed residual block per chunk of data";
  j["outer_iterations"] = f.outer_iterations;
  j["solver_iterations"] = f.solver_iterations;
  j["n_items"] = f.n_items;
  j["n_used"] = f.n_used;
  j["n_rejected_invalid"] = f.n_rejected_invalid;
  j["n_rejected_outliers"] = f.n_rejected_outliers;
  j["n_downweighted"] = f.n_downweighted;
  j["rms"] = f.rms;
  j["robust_sigma"] = f.robust_sigma;
  j["condition"] = f.condition;
  j["solve_seconds"] = f.solve_seconds;
  const int p = static_cast<int>(names.size()), nc = f.grid.coefficients();
  j["parameter_names"] = names;
  if (f.coefficients.rows() == nc && f.coefficients.cols() == p)
    j["coefficients"] = matrix_json(f.coefficients * unit.asDiagonal());
  j["covariance_method"] = "Huber sandwich m/(m-q) A'^-1 B A'^-1 over all coefficients";
  nlohmann::json blocks = nlohmann::json::array();
  if (f.covariance.rows() == static_cast<Eigen::Index>(p) * nc) {
    for (int a = 0; a < nc; ++a) {
      for (int b = a; b < std::min(a + 4, nc); ++b) {
        const Eigen::MatrixXd blk = unit.asDiagonal() * f.covariance.block(a * p, b * p, p, p) * unit.asDiagonal();
        blocks.push_back({{"i", a}, {"j", b}, {"matrix", matrix_json(blk)}});
      }
    }
  }
  j["covariance_blocks"] = blocks;
  if (!f.support.empty()) {
    nlohmann::json u = nlohmann::json::array();
    for (const auto& s : f.support)
      u.push_back({{"t0_tai_s", s.t0}, {"t1_tai_s", s.t1}, {"delta_chi2", s.delta_chi2}, {"items", s.items}});
    j["unit_support"] = u;
  }
  return j;
}

SplineFit read_fit_json(const nlohmann::json& j, const std::vector<std::string>& names, const Eigen::VectorXd& unit) {
  SplineFit f;
  const int p = static_cast<int>(names.size());
  if (j.at("parameter_names").get<std::vector<std::string>>() != names)
    throw std::runtime_error("parameter_names do not match the options");
  f.grid = UniformCubic(j.at("t0_tai_s").get<double>(), j.at("spacing_s").get<double>(), j.at("intervals").get<int>());
  const int nc = f.grid.coefficients();
  const Eigen::VectorXd inv = unit.cwiseInverse();
  f.coefficients = matrix_from(j.at("coefficients"), nc, p, "coefficients") * inv.asDiagonal();
  f.covariance = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(nc) * p, static_cast<Eigen::Index>(nc) * p);
  for (const auto& b : j.at("covariance_blocks")) {
    const int a = b.at("i").get<int>(), c = b.at("j").get<int>();
    if (a < 0 || c < a || c >= nc || c - a > 3) throw std::runtime_error("covariance block index out of range");
    const Eigen::MatrixXd blk = inv.asDiagonal() * matrix_from(b.at("matrix"), p, p, "covariance block") * inv.asDiagonal();
    f.covariance.block(a * p, c * p, p, p) = blk;
    f.covariance.block(c * p, a * p, p, p) = blk.transpose();
  }
  f.usable = j.at("usable").get<bool>();
  f.converged = j.at("converged").get<bool>();
  f.reason = j.value("reason", std::string());
  f.robust_sigma = j.at("robust_sigma").get<double>();
  f.rms = j.at("rms").get<double>();
  f.condition = j.at("condition").get<double>();
  f.n_used = j.at("n_used").get<std::size_t>();
  if (const auto it = j.find("unit_support"); it != j.end())
    for (const auto& s : *it)
      f.support.push_back({s.at("t0_tai_s").get<double>(), s.at("t1_tai_s").get<double>(), s.at("delta_chi2").get<double>(),
                           s.at("items").get<std::size_t>()});
  return f;
}

}  // namespace fgmcal::spline
