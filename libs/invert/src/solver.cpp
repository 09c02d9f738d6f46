// The Gauss–Newton / IRLS solver of the joint inversion (all the Eigen-heavy
// work of the library lives in this translation unit).
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <thread>

#include "fgmcal/core/rotation.hpp"
#include "fgmcal/geomag/design.hpp"
#include "fgmcal/invert/inversion.hpp"
#include "fgmcal/robust/huber.hpp"
#include "fgmcal/robust/stats.hpp"

namespace fgmcal::invert {

using Mat3 = Eigen::Matrix3d;
using Vec3 = Eigen::Vector3d;

const char* class_name(int c) {
  static const char* names[] = {"Swarm F", "Swarm B_N", "Swarm B_E", "Swarm B_C", "MSS-1 B_N", "MSS-1 B_E", "MSS-1 B_C"};
  return c >= 0 && c < kClassCount ? names[c] : "?";
}

std::string parameter_name(const Layout& l, int k) {
  auto sh = [](const char* g, const char* h, int i) {
    int n = 1;
    while ((n + 1) * (n + 1) - 1 <= i) ++n;
    const int j = i - (n * n - 1);  // 0: m = 0; odd: g_n^m; even: h_n^m
    const int m = (j + 1) / 2;
    return std::string(j == 0 || j % 2 == 1 ? g : h) + "_" + std::to_string(n) + "^" + std::to_string(m);
  };
  if (k < l.external_at()) return sh("g", "h", k);
  if (k < l.dst_at()) return sh("q", "s", k - l.external_at());
  if (k < l.euler_at(0)) return sh("dst_q", "dst_s", k - l.dst_at());
  const int set = (k - l.euler_at(0)) / 3, a = (k - l.euler_at(0)) % 3;
  static const char* angle[] = {"alpha", "beta", "gamma"};
  return std::string(angle[a]) + "[" + std::to_string(set) + "]";
}

namespace {

using robust::huber_loss;
using robust::huber_weight;

// Per-thread evaluation of one observation: residuals, and design rows when asked.
class RowMaker {
 public:
  RowMaker(const Layout& l, const SolverOptions& o)
      : l_(l), q1_(o.q1_induction), bi_(o.internal_degree), be_(std::max(1, o.external_degree)),
        br_(bi_.count()), bt_(bi_.count()), bp_(bi_.count()), er_(be_.count()), et_(be_.count()), ep_(be_.count()) {}

  // Returns the number of rows (1 or 3); rows into A (row-major, rows × np) when A is not null.
  int evaluate(const Observation& ob, const Eigen::VectorXd& x, const std::vector<Mat3>& R,
               const std::vector<std::array<Mat3, 3>>& D, double* res, int* cls, double* A) {
    const int np = l_.size();
    bi_.compute(geomag::Source::internal, ob.r_km, ob.theta, ob.phi, br_.data(), bt_.data(), bp_.data());
    be_.compute(geomag::Source::external, ob.r_km, ob.theta, ob.phi, er_.data(), et_.data(), ep_.data());
    // Field rows in NEC: N = −B_θ, E = B_φ, C = −B_r.
    thread_local std::vector<double> rows;
    rows.assign(3 * np, 0.0);
    double* rn = rows.data();
    double* re = rn + np;
    double* rc = re + np;
    for (int k = 0; k < l_.ni; ++k) {
      rn[k] = -bt_[k];
      re[k] = bp_[k];
      rc[k] = -br_[k];
    }
    for (int k = 0; k < l_.ne; ++k) {
      rn[l_.external_at() + k] = -et_[k];
      re[l_.external_at() + k] = ep_[k];
      rc[l_.external_at() + k] = -er_[k];
    }
    for (int j = 0; j < 3; ++j) {
      const int c = l_.dst_at() + j;
      rn[c] = -ob.dst * (et_[j] + q1_ * bt_[j]);
      re[c] = ob.dst * (ep_[j] + q1_ * bp_[j]);
      rc[c] = -ob.dst * (er_[j] + q1_ * br_[j]);
    }
    const int nf = l_.dst_at() + 3;  // field columns
    Vec3 model(0, 0, 0);
    for (int k = 0; k < nf; ++k) {
      model[0] += rn[k] * x[k];
      model[1] += re[k] * x[k];
      model[2] += rc[k] * x[k];
    }
    if (ob.kind == Kind::swarm_scalar) {
      const double f = model.norm();
      res[0] = ob.value[0] - f;
      cls[0] = kSwarmF;
      if (A) {
        // F cannot be linearised about a (near-)zero model field — a zero start: the row waits
        // until the vector data have given the field (any field at LEO exceeds 15 000 nT).
        const Vec3 u = f > 1000.0 ? Vec3(model / f) : Vec3::Zero();
        for (int k = 0; k < np; ++k) A[k] = k < nf ? u[0] * rn[k] + u[1] * re[k] + u[2] * rc[k] : 0.0;
      }
      return 1;
    }
    Vec3 obs = ob.value;
    const bool mss = ob.kind == Kind::mss1_vector;
    if (mss) obs = ob.nec_from_asc * (R[ob.segment].transpose() * ob.value);
    for (int c = 0; c < 3; ++c) {
      res[c] = obs[c] - model[c];
      cls[c] = (mss ? kMssN : kSwarmN) + c;
    }
    if (A) {
      for (int c = 0; c < 3; ++c) std::copy(rows.data() + c * np, rows.data() + (c + 1) * np, A + c * np);
      if (mss) {
        const int e0 = l_.euler_at(ob.segment);
        for (int a = 0; a < 3; ++a) {
          const Vec3 d = -(ob.nec_from_asc * (D[ob.segment][a].transpose() * ob.value));
          for (int c = 0; c < 3; ++c) A[c * np + e0 + a] = d[c];
        }
      }
    }
    return 3;
  }

 private:
  const Layout& l_;
  double q1_;
  geomag::DesignBasis bi_, be_;
  std::vector<double> br_, bt_, bp_, er_, et_, ep_;
};

struct State {
  std::vector<Mat3> R;
  std::vector<std::array<Mat3, 3>> D;
};

State rotations(const Layout& l, const Eigen::VectorXd& x) {
  State s;
  for (int k = 0; k < l.sets; ++k) {
    const std::array<double, 3> e{x[l.euler_at(k)], x[l.euler_at(k) + 1], x[l.euler_at(k) + 2]};
    s.R.push_back(rotation::dcm_from_euler323(e));
    s.D.push_back(rotation::dcm_euler323_partials(e));
  }
  return s;
}

// Runs f(thread index, begin, end) over [0, n) on `threads` threads.
template <class F>
void parallel(std::size_t n, int threads, F&& f) {
  const std::size_t t = static_cast<std::size_t>(std::max(1, threads));
  if (t == 1 || n < 1000) {
    f(0, std::size_t{0}, n);
    return;
  }
  std::vector<std::thread> pool;
  std::vector<std::exception_ptr> errors(t);
  for (std::size_t i = 0; i < t; ++i) {
    pool.emplace_back([&, i] {
      try {
        f(i, n * i / t, n * (i + 1) / t);
      } catch (...) {
        errors[i] = std::current_exception();
      }
    });
  }
  for (auto& th : pool) th.join();
  for (auto& e : errors)
    if (e) std::rethrow_exception(e);
}

struct Residuals {
  std::vector<std::array<double, 3>> r;
  std::vector<std::array<int, 3>> cls;
  std::vector<std::uint8_t> rows;
};

}  // namespace

Solution solve(const std::vector<Observation>& obs, const SolverOptions& o, const Start& start) {
  if (o.internal_degree < 1) throw std::invalid_argument("internal degree must be at least 1");
  if (o.external_degree < 0) throw std::invalid_argument("external degree must not be negative");
  Layout L;
  L.ni = geomag::coefficient_count(o.internal_degree);
  L.ne = geomag::coefficient_count(o.external_degree);
  L.sets = std::max(1, o.euler_sets);
  const int np = L.size();
  const int threads = o.threads > 0 ? o.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  Solution sol;
  sol.layout = L;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(np);
  for (int k = 0; k < L.ni && k < static_cast<int>(start.internal.size()); ++k) x[k] = start.internal[k];
  for (int s = 0; s < L.sets; ++s) {
    const auto e = s < static_cast<int>(start.euler_rad.size()) ? start.euler_rad[s] : std::array<double, 3>{};
    for (int a = 0; a < 3; ++a) x[L.euler_at(s) + a] = e[a];
  }
  // Euler columns of sets without data would make the matrix singular: check up front.
  std::vector<std::size_t> per_set(L.sets, 0);
  std::size_t n_data = 0;
  for (const auto& ob : obs) {
    if (ob.kind == Kind::mss1_vector) {
      if (ob.segment < 0 || ob.segment >= L.sets) throw std::invalid_argument("observation with an Euler set out of range");
      ++per_set[ob.segment];
    }
    n_data += ob.kind == Kind::swarm_scalar ? 1 : 3;
  }
  for (int s = 0; s < L.sets; ++s)
    if (per_set[s] == 0) throw std::runtime_error("Euler-angle set " + std::to_string(s) + " has no MSS-1 data");
  if (n_data <= static_cast<std::size_t>(np)) {
    throw std::runtime_error("too few data (" + std::to_string(n_data) + ") for " + std::to_string(np) + " parameters");
  }
  sol.n_data = n_data;

  Residuals rs;
  rs.r.resize(obs.size());
  rs.cls.resize(obs.size());
  rs.rows.resize(obs.size());
  std::array<double, kClassCount> sigma{};
  auto compute_residuals = [&] {
    const State st = rotations(L, x);
    parallel(obs.size(), threads, [&](std::size_t, std::size_t a, std::size_t b) {
      RowMaker rm(L, o);
      for (std::size_t i = a; i < b; ++i)
        rs.rows[i] = static_cast<std::uint8_t>(rm.evaluate(obs[i], x, st.R, st.D, rs.r[i].data(), rs.cls[i].data(), nullptr));
    });
    // Robust scale per class (MAD), and the mean Huber loss.
    std::array<std::vector<double>, kClassCount> by;
    for (std::size_t i = 0; i < obs.size(); ++i)
      for (int c = 0; c < rs.rows[i]; ++c) by[rs.cls[i][c]].push_back(rs.r[i][c]);
    std::vector<double> scratch;
    for (int c = 0; c < kClassCount; ++c) sigma[c] = by[c].empty() ? 1.0 : std::max(1e-3, robust::mad_sigma(by[c], scratch));  // floor 1 pT: below any instrument
    double loss = 0.0;
    for (std::size_t i = 0; i < obs.size(); ++i)
      for (int c = 0; c < rs.rows[i]; ++c) loss += huber_loss(rs.r[i][c] / sigma[rs.cls[i][c]], o.huber_k);
    return loss / static_cast<double>(n_data);
  };
  // Normal equations N = Aᵀ W A, b = Aᵀ W r with W = Huber weight / σ², assembled per
  // thread in blocks of rows (each a rank-k update of the lower triangle).
  Eigen::MatrixXd N(np, np);
  Eigen::VectorXd rhs(np);
  auto assemble = [&] {
    const State st = rotations(L, x);
    const int t = threads;
    std::vector<Eigen::MatrixXd> Ns(t, Eigen::MatrixXd::Zero(np, np));
    std::vector<Eigen::VectorXd> bs(t, Eigen::VectorXd::Zero(np));
    parallel(obs.size(), t, [&](std::size_t ti, std::size_t a, std::size_t b) {
      RowMaker rm(L, o);
      constexpr int kRows = 96;
      Eigen::MatrixXd X(np, kRows);
      Eigen::VectorXd y(kRows);
      std::vector<double> A(3 * np);
      double r[3];
      int cls[3];
      int fill = 0;
      auto flush = [&] {
        if (fill == 0) return;
        Ns[ti].selfadjointView<Eigen::Lower>().rankUpdate(X.leftCols(fill));
        bs[ti].noalias() += X.leftCols(fill) * y.head(fill);
        fill = 0;
      };
      for (std::size_t i = a; i < b; ++i) {
        const int nr = rm.evaluate(obs[i], x, st.R, st.D, r, cls, A.data());
        for (int c = 0; c < nr; ++c) {
          const double s = sigma[cls[c]];
          const double sw = std::sqrt(huber_weight(r[c] / s, o.huber_k)) / s;
          X.col(fill) = sw * Eigen::Map<const Eigen::VectorXd>(A.data() + c * np, np);
          y[fill] = sw * r[c];
          if (++fill == kRows) flush();
        }
      }
      flush();
    });
    N.setZero();
    rhs.setZero();
    for (int k = 0; k < t; ++k) {
      N += Ns[k];
      rhs += bs[k];
    }
    N.triangularView<Eigen::StrictlyUpper>() = N.transpose();
  };
  // Least constrained direction of the Jacobi-scaled matrix, for messages and the condition number.
  auto diagnose = [&](double& condition) {
    const Eigen::VectorXd d = N.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
    const Eigen::MatrixXd S = d.asDiagonal() * N * d.asDiagonal();
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(S);
    const auto& ev = es.eigenvalues();
    condition = ev[0] > 0 ? ev[np - 1] / ev[0] : std::numeric_limits<double>::infinity();
    int worst = 0;
    es.eigenvectors().col(0).cwiseAbs().maxCoeff(&worst);
    return parameter_name(L, worst);
  };

  double misfit = compute_residuals();
  sol.misfit_history.push_back(misfit);
  for (int it = 0; it < o.max_iterations; ++it) {
    assemble();
    const Eigen::LLT<Eigen::MatrixXd> llt(N);
    if (llt.info() != Eigen::Success) {
      double cond = 0;
      const std::string p = diagnose(cond);
      throw std::runtime_error("normal matrix is not positive definite (least constrained parameter " + p +
                               "): the data do not determine the model");
    }
    const Eigen::VectorXd step = llt.solve(rhs);
    // Weighted sum of squares the step removes, per datum (in units of the class scales).
    const double gain = step.dot(N.selfadjointView<Eigen::Lower>() * step) / static_cast<double>(n_data);
    x += step;
    ++sol.iterations;
    const double next = compute_residuals();
    sol.misfit_history.push_back(next);
    const bool small = (std::abs(misfit - next) <= o.misfit_tolerance * next && it > 0) || gain < 1e-10;
    misfit = next;
    if (o.progress) o.progress(static_cast<std::size_t>(it + 1), static_cast<std::size_t>(o.max_iterations), "iteration " + std::to_string(it + 1));
    if (small) {
      sol.converged = true;
      break;
    }
  }
  // Covariance at the solution.
  assemble();
  const std::string worst = diagnose(sol.condition);
  if (!(sol.condition < o.max_condition)) {
    throw std::runtime_error("normal matrix too ill-conditioned (" + std::to_string(sol.condition) +
                             ", least constrained parameter " + worst + ")");
  }
  const Eigen::LLT<Eigen::MatrixXd> llt(N);
  if (llt.info() != Eigen::Success) throw std::runtime_error("normal matrix is not positive definite at the solution");
  double chi2 = 0.0;
  for (std::size_t i = 0; i < obs.size(); ++i) {
    for (int c = 0; c < rs.rows[i]; ++c) {
      const double u = rs.r[i][c] / sigma[rs.cls[i][c]];
      chi2 += huber_weight(u, o.huber_k) * u * u;
      sol.n_downweighted += std::abs(u) > o.huber_k;
    }
  }
  sol.misfit_scale = std::sqrt(chi2 / static_cast<double>(n_data - static_cast<std::size_t>(np)));
  const Eigen::MatrixXd Ninv = llt.solve(Eigen::MatrixXd::Identity(np, np));
  sol.sigma = sol.misfit_scale * Ninv.diagonal().cwiseMax(0.0).cwiseSqrt();
  // Along-track correlation of the residuals, per class, in observation order.
  {
    std::array<std::vector<double>, kClassCount> ts, vs;
    for (std::size_t i = 0; i < obs.size(); ++i) {
      for (int c = 0; c < rs.rows[i]; ++c) {
        ts[rs.cls[i][c]].push_back(obs[i].mjd2000 * 86400.0);
        vs[rs.cls[i][c]].push_back(rs.r[i][c]);
      }
    }
    double all = 0.0, mss = 0.0;
    std::size_t n_all = 0, n_mss = 0;
    for (int c = 0; c < kClassCount; ++c) {
      sol.correlation_time[c] = robust::correlation_time(ts[c], vs[c]);
      all += sol.correlation_time[c] * static_cast<double>(vs[c].size());
      n_all += vs[c].size();
      if (c >= kMssN) {
        mss += sol.correlation_time[c] * static_cast<double>(vs[c].size());
        n_mss += vs[c].size();
      }
    }
    const double f_all = std::sqrt(all / static_cast<double>(std::max<std::size_t>(1, n_all)));
    const double f_mss = std::sqrt(mss / static_cast<double>(std::max<std::size_t>(1, n_mss)));
    sol.sigma_correlated = sol.sigma;
    for (int k = 0; k < np; ++k) sol.sigma_correlated[k] *= k >= L.euler_at(0) ? f_mss : f_all;
  }
  sol.parameters = x;
  sol.class_sigma = sigma;
  sol.residuals = std::move(rs.r);
  for (std::size_t i = 0; i < obs.size(); ++i)
    if (rs.rows[i] == 1) sol.residuals[i][1] = sol.residuals[i][2] = 0.0;
  return sol;
}

}  // namespace fgmcal::invert
