// Spline fits from linearized bins (see linearized.hpp). Eigen only: no Ceres here.
#include "fgmcal/spline/linearized.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <sys/stat.h>

#include <cerrno>
#include <cstring>

#include "fgmcal/core/files.hpp"
#include "fgmcal/core/paged.hpp"
#include "fgmcal/dataset/dataset.hpp"
#include "fgmcal/robust/huber.hpp"
#include "reasons.hpp"

namespace fgmcal::spline {
namespace {

// The uniform cubic weights as polynomials in u: B_d(u) = Σ_e M[d][e] u^e (bspline.hpp).
constexpr double kM[4][4] = {{1.0 / 6, -3.0 / 6, 3.0 / 6, -1.0 / 6},
                             {4.0 / 6, 0.0, -6.0 / 6, 3.0 / 6},
                             {1.0 / 6, 3.0 / 6, 3.0 / 6, -3.0 / 6},
                             {0.0, 0.0, 0.0, 1.0 / 6}};

constexpr double kBinomial[7][7] = {{1, 0, 0, 0, 0, 0, 0},  {1, 1, 0, 0, 0, 0, 0},   {1, 2, 1, 0, 0, 0, 0},
                                    {1, 3, 3, 1, 0, 0, 0},  {1, 4, 6, 4, 1, 0, 0},   {1, 5, 10, 10, 5, 1, 0},
                                    {1, 6, 15, 20, 15, 6, 1}};

// Σ u^n F from Σ s^k F with u = o + κ s, for n < count.
template <class T, std::size_t K>
std::array<T, K> shifted(const std::array<T, K>& s, double o, double kappa) {
  std::array<T, K> out;
  for (std::size_t n = 0; n < K; ++n) {
    out[n] = T::Zero(s[0].rows(), s[0].cols());
    for (std::size_t k = 0; k <= n; ++k)
      out[n] += (kBinomial[n][k] * std::pow(o, static_cast<double>(n - k)) * std::pow(kappa, static_cast<double>(k))) * s[k];
  }
  return out;
}

// The 4p × 4p block Σ B_d B_d' F of a bin from its shifted moments.
Eigen::MatrixXd block_of(const std::array<Eigen::MatrixXd, 7>& t) {
  const Eigen::Index p = t[0].rows();
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(4 * p, 4 * p);
  for (int d = 0; d < 4; ++d)
    for (int dd = 0; dd < 4; ++dd)
      for (int e = 0; e < 4; ++e)
        for (int f = 0; f < 4; ++f) {
          const double c = kM[d][e] * kM[dd][f];
          if (c != 0.0) out.block(d * p, dd * p, p, p) += c * t[static_cast<std::size_t>(e + f)];
        }
  return out;
}

// The 4p vector Σ B_d J y of a bin from its shifted moments.
Eigen::VectorXd vector_of(const std::array<Eigen::VectorXd, 4>& t) {
  const Eigen::Index p = t[0].size();
  Eigen::VectorXd out = Eigen::VectorXd::Zero(4 * p);
  for (int d = 0; d < 4; ++d)
    for (int e = 0; e < 4; ++e) out.segment(d * p, p) += kM[d][e] * t[static_cast<std::size_t>(e)];
  return out;
}

// Where a bin sits on the grid: its interval, o and κ; false when it crosses a knot.
bool place(const LinearizedBin& b, const UniformCubic& grid, int& interval, double& o, double& kappa) {
  interval = grid.interval(b.t0 + 0.5 * b.length);
  const double h = grid.spacing(), lo = grid.knot(interval), hi = grid.knot(interval + 1);
  const double tol = 1e-6 * h;
  if (b.t0 < lo - tol || b.t0 + b.length > hi + tol) return false;
  o = (b.t0 - lo) / h;
  kappa = b.length / h;
  return true;
}

// The curve's four coefficient blocks of an interval, stacked (4p).
Eigen::VectorXd local(const SplineFit& fit, int interval) {
  const Eigen::Index p = fit.coefficients.cols();
  Eigen::VectorXd c(4 * p);
  for (int d = 0; d < 4; ++d) c.segment(d * p, p) = fit.coefficients.row(interval + d).transpose();
  return c;
}

}  // namespace

std::vector<LinearizedBin> linearize(const SplineModel& model, const Eigen::VectorXd& x0, double t_begin, double t_end,
                                     const LinearizeOptions& o) {
  const int p = model.parameters(), m = model.components();
  if (x0.size() != p) throw std::invalid_argument("linearize: x0 has " + std::to_string(x0.size()) + " values, the model " + std::to_string(p));
  if (!(o.bin_seconds > 0.0) || !(t_end > t_begin)) throw std::invalid_argument("linearize: empty period or bin");
  const std::size_t n = model.size();
  // Residuals at x0 of the valid items of the period, for the scale.
  std::vector<std::uint8_t> state(n, 1);  // 0 used, 1 invalid or outside, 2 gross outlier
  std::vector<double> r(n * static_cast<std::size_t>(m), 0.0), all;
  all.reserve(n * static_cast<std::size_t>(m));
  for (std::size_t i = 0; i < n; ++i) {
    const double t = model.time(i);
    if (!(t >= t_begin && t < t_end) || !model.valid(i)) continue;
    model.evaluate(i, x0.data(), r.data() + i * m, nullptr);
    bool finite = true;
    for (int c = 0; c < m; ++c) finite = finite && std::isfinite(r[i * m + c]);
    if (!finite) continue;
    state[i] = 0;
    for (int c = 0; c < m; ++c) all.push_back(r[i * m + c]);
  }
  double med = 0.0, sigma = 1e-9;
  if (!all.empty()) {
    std::vector<double> scratch = all;
    med = robust::median_inplace(scratch);
    sigma = std::max(robust::mad_sigma(all, scratch), 1e-9);
  }
  all = {};
  for (std::size_t i = 0; i < n; ++i) {
    if (state[i] != 0) continue;
    for (int c = 0; c < m; ++c)
      if (std::abs(r[i * m + c] - med) > o.gross_sigma * sigma) state[i] = 2;
  }

  const auto nbins = static_cast<std::size_t>(std::ceil((t_end - t_begin) / o.bin_seconds - 1e-9));
  std::vector<LinearizedBin> bins(std::max<std::size_t>(nbins, 1));
  const double h = o.huber_k * sigma;
  // Per bin, the lower triangles of four sums for e = 0 … 6 (items inside the threshold: Σ s^e F
  // and Σ r0² s^e F; beyond it: Σ s^e F and Σ w s^e F, F = JJᵀ), from which N = in + out_w,
  // A = in, B = in_r² + h²·out and U = in + out: two sums an item instead of four.
  const auto tri = static_cast<std::size_t>(p * (p + 1) / 2);
  enum { kIn = 0, kInR2 = 1, kOut = 2, kOutW = 3 };
  std::vector<double> acc(4 * 7 * tri);
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J(m, p);
  Eigen::VectorXd rr(m);
  std::vector<double> F(tri);
  auto finish = [&](LinearizedBin& b) {
    auto full = [&](int set, int e) {
      Eigen::MatrixXd M(p, p);
      const double* a = acc.data() + (static_cast<std::size_t>(set) * 7 + static_cast<std::size_t>(e)) * tri;
      std::size_t k = 0;
      for (int i = 0; i < p; ++i)
        for (int j = 0; j <= i; ++j, ++k) M(i, j) = M(j, i) = a[k];
      return M;
    };
    for (int e = 0; e < 7; ++e) {
      const Eigen::MatrixXd in = full(kIn, e), out = full(kOut, e);
      b.A[e] = in;
      b.U[e] = in + out;
      b.N[e] = in + full(kOutW, e);
      b.B[e] = full(kInR2, e) + (h * h) * out;
    }
    std::fill(acc.begin(), acc.end(), 0.0);
  };
  std::size_t k_open = 0;
  for (std::size_t k = 0; k < bins.size(); ++k) {
    LinearizedBin& b = bins[k];
    b.t0 = t_begin + static_cast<double>(k) * o.bin_seconds;
    b.length = std::min(o.bin_seconds, t_end - b.t0);
    b.x0 = x0;
    b.sigma = sigma;
    b.components = m;
    for (int e = 0; e < 4; ++e) {
      b.n[e].setZero(p);
      b.u[e].setZero(p);
    }
    b.magnitude_min = std::numeric_limits<double>::infinity();
    b.magnitude_max = 0.0;
  }
  for (std::size_t i = 0; i < n; ++i) {
    const double t = model.time(i);
    if (!(t >= t_begin && t < t_end)) continue;
    const auto k = std::min(bins.size() - 1, static_cast<std::size_t>((t - t_begin) / o.bin_seconds));
    if (k < k_open) throw std::invalid_argument("linearize: items not in time order at item " + std::to_string(i));
    while (k_open < k) finish(bins[k_open++]);  // items in time order: a bin is done when the next begins
    LinearizedBin& b = bins[k];
    ++b.items;
    if (state[i] == 1) {
      ++b.rejected_invalid;
      continue;
    }
    if (state[i] == 2) {
      ++b.rejected_outliers;
      continue;
    }
    ++b.used;
    model.evaluate(i, x0.data(), rr.data(), J.data());
    const double s = std::clamp((t - b.t0) / b.length, 0.0, 1.0);
    double sp[7];
    sp[0] = 1.0;
    for (int e = 1; e < 7; ++e) sp[e] = sp[e - 1] * s;
    for (int c = 0; c < m; ++c) {
      const double* jr = J.data() + static_cast<std::ptrdiff_t>(c) * p;
      double jx = 0.0;
      for (int j = 0; j < p; ++j) jx += jr[j] * x0[j];
      const double y = rr[c] - jx;
      const bool inside = std::abs(rr[c]) <= h;
      const double w = inside ? 1.0 : h / std::abs(rr[c]);
      b.downweighted += !inside;
      std::size_t q = 0;
      for (int a = 0; a < p; ++a)
        for (int j = 0; j <= a; ++j) F[q++] = jr[a] * jr[j];
      const double second = inside ? rr[c] * rr[c] : w;  // the weight of the item's second sum
      double* s0 = acc.data() + static_cast<std::size_t>(inside ? kIn : kOut) * 7 * tri;
      double* s1 = acc.data() + static_cast<std::size_t>(inside ? kInR2 : kOutW) * 7 * tri;
      for (int e = 0; e < 7; ++e) {
        const double c0 = sp[e], c1 = sp[e] * second;
        double* a0 = s0 + static_cast<std::size_t>(e) * tri;
        double* a1 = s1 + static_cast<std::size_t>(e) * tri;
        for (std::size_t q2 = 0; q2 < tri; ++q2) {
          a0[q2] += c0 * F[q2];
          a1[q2] += c1 * F[q2];
        }
      }
      for (int e = 0; e < 4; ++e)
        for (int j = 0; j < p; ++j) {
          b.u[e][j] += sp[e] * y * jr[j];
          b.n[e][j] += w * sp[e] * y * jr[j];
        }
      b.yy += y * y;
      b.wyy += w * y * y;
    }
  }
  while (k_open < bins.size()) finish(bins[k_open++]);
  return bins;
}

void note_magnitude(std::vector<LinearizedBin>& bins, double t, double m) {
  if (bins.empty() || !std::isfinite(m)) return;
  const double t0 = bins.front().t0, len = bins.front().length;
  if (!(t >= t0 && t < bins.back().t0 + bins.back().length)) return;
  LinearizedBin& b = bins[std::min(bins.size() - 1, static_cast<std::size_t>((t - t0) / len))];
  b.magnitude_min = std::min(b.magnitude_min, m);
  b.magnitude_max = std::max(b.magnitude_max, m);
}

SplineFit fit_linearized(const std::vector<const LinearizedBin*>& bins, const UniformCubic& grid,
                         const LinearizedFitOptions& o) {
  const auto started = std::chrono::steady_clock::now();
  SplineFit res;
  res.grid = grid;
  const int ncoef = grid.coefficients(), nint = grid.intervals();
  auto unusable = [&](std::string why) {
    res.usable = false;
    res.reason = std::move(why);
    res.solve_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    return res;
  };
  if (bins.empty()) return unusable("no data");
  const auto p = static_cast<int>(bins.front()->x0.size());
  const int q = p * ncoef;
  res.coefficients = bins.front()->x0.transpose().replicate(ncoef, 1);
  Eigen::MatrixXd N = Eigen::MatrixXd::Zero(q, q), Ap = N, B = N, U = N;
  Eigen::VectorXd v = Eigen::VectorXd::Zero(q), vu = v;
  double yy = 0.0, s2 = 0.0;
  std::vector<std::size_t> per_interval(static_cast<std::size_t>(nint), 0);
  std::size_t used = 0, comps = 0;  // items and residual components used
  for (const LinearizedBin* b : bins) {
    if (b->x0.size() != p) throw std::invalid_argument("fit_linearized: bins of different parameter counts");
    res.n_items += b->items;
    if (b->used == 0) {
      res.n_rejected_invalid += b->rejected_invalid;
      res.n_rejected_outliers += b->rejected_outliers;
      continue;
    }
    if (!(b->t0 >= grid.t0() - 1e-6 && b->t0 + b->length <= grid.t_end() + 1e-6)) {
      res.n_rejected_invalid += b->items;
      continue;
    }
    int iv = 0;
    double off = 0.0, kappa = 0.0;
    if (!place(*b, grid, iv, off, kappa))
      return unusable("a bin from " + dataset::utc_date(b->t0) + " crosses a knot: the grid's knots must lie on bin boundaries");
    res.n_rejected_invalid += b->rejected_invalid;
    res.n_rejected_outliers += b->rejected_outliers;
    res.n_downweighted += b->downweighted;
    per_interval[static_cast<std::size_t>(iv)] += b->used;
    used += b->used;
    comps += b->used * static_cast<std::size_t>(b->components);
    s2 += static_cast<double>(b->used) * b->sigma * b->sigma;
    const Eigen::Index at = static_cast<Eigen::Index>(iv) * p;
    N.block(at, at, 4 * p, 4 * p) += block_of(shifted(b->N, off, kappa));
    Ap.block(at, at, 4 * p, 4 * p) += block_of(shifted(b->A, off, kappa));
    B.block(at, at, 4 * p, 4 * p) += block_of(shifted(b->B, off, kappa));
    U.block(at, at, 4 * p, 4 * p) += block_of(shifted(b->U, off, kappa));
    v.segment(at, 4 * p) += vector_of(shifted(b->n, off, kappa));
    vu.segment(at, 4 * p) += vector_of(shifted(b->u, off, kappa));
    yy += b->yy;
  }
  if (std::string why = detail::sparse_interval(grid, per_interval, o.min_items_per_interval); !why.empty())
    return unusable(std::move(why));
  res.n_used = used;
  if (used < std::max(o.min_items, static_cast<std::size_t>(10 * q))) return unusable("too few items (" + std::to_string(used) + ")");

  // min Σ w (y + aᵀc)²: N c = −v, on the Jacobi-scaled matrix (parameters of very different scales).
  const Eigen::VectorXd d = N.diagonal().cwiseMax(0.0).cwiseSqrt().cwiseInverse().unaryExpr([](double x) {
    return std::isfinite(x) ? x : 0.0;
  });
  const Eigen::MatrixXd Ns = d.asDiagonal() * N * d.asDiagonal();
  {
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Ns, Eigen::EigenvaluesOnly);
    const double lmin = es.eigenvalues().minCoeff(), lmax = es.eigenvalues().maxCoeff();
    res.condition = lmin > 0.0 ? lmax / lmin : std::numeric_limits<double>::infinity();
  }
  const Eigen::VectorXd c = d.asDiagonal() * Ns.ldlt().solve(-(d.asDiagonal() * v));
  for (int k = 0; k < ncoef; ++k) res.coefficients.row(k) = c.segment(static_cast<Eigen::Index>(k) * p, p).transpose();

  const auto mres = static_cast<double>(comps);
  res.rms = std::sqrt(std::max(0.0, yy + 2.0 * c.dot(vu) + c.dot(U * c)) / std::max(mres, 1.0));
  res.robust_sigma = std::sqrt(s2 / std::max(static_cast<double>(used), 1.0));
  const Eigen::MatrixXd Ai = Ap.ldlt().solve(Eigen::MatrixXd::Identity(q, q));
  res.covariance = (mres / (mres - q)) * Ai * B * Ai;
  res.outer_iterations = 1;
  res.solver_iterations = 1;
  res.converged = true;
  res.solve_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  if (!res.coefficients.allFinite() || !res.covariance.allFinite()) return unusable("non-finite solution");
  if (res.condition > o.max_condition) return unusable(detail::ill_conditioned(res.condition));
  res.usable = true;
  return res;
}

// ΣF(y + J·x(t))² of a bin at the curve from its moments M (of JJᵀ), v (of J y) and Σy²:
// yy + 2 c·v + cᵀMc with c the bin's interval's coefficients (NaN when the grid lacks it).
static double quadratic_at(const LinearizedBin& b, const SplineFit& fit, const std::array<Eigen::MatrixXd, 7>& M,
                           const std::array<Eigen::VectorXd, 4>& v, double yy) {
  int iv = 0;
  double off = 0.0, kappa = 0.0;
  if (!place(b, fit.grid, iv, off, kappa) || fit.coefficients.rows() < iv + 4) return std::nan("");
  const Eigen::VectorXd c = local(fit, iv);
  return yy + 2.0 * c.dot(vector_of(shifted(v, off, kappa))) + c.dot(block_of(shifted(M, off, kappa)) * c);
}

double sum_squares_at(const LinearizedBin& b, const SplineFit& fit) {
  if (b.used == 0) return 0.0;
  return std::max(0.0, quadratic_at(b, fit, b.U, b.u, b.yy));
}

double delta_chi2_at(const LinearizedBin& b, const SplineFit& fit) {
  if (b.used == 0 || !(b.sigma > 0.0)) return 0.0;
  const double at_curve = quadratic_at(b, fit, b.N, b.n, b.wyy);
  const double at_x0 = b.wyy + 2.0 * b.x0.dot(b.n[0]) + b.x0.dot(b.N[0] * b.x0);
  return (at_curve - at_x0) / (b.sigma * b.sigma);
}

std::vector<UnitSupport> unit_support(const SplineFit& fit, const std::vector<std::vector<const LinearizedBin*>>& unit_bins,
                                      const std::vector<std::array<double, 2>>& spans) {
  if (unit_bins.size() != spans.size()) throw std::invalid_argument("unit_support: one span per unit");
  std::vector<UnitSupport> out;
  if (!fit.usable) return out;
  for (std::size_t k = 0; k < spans.size(); ++k) {
    UnitSupport u{spans[k][0], spans[k][1], 0.0, 0};
    for (const LinearizedBin* b : unit_bins[k]) {
      u.delta_chi2 += delta_chi2_at(*b, fit);
      u.items += b->used;
    }
    out.push_back(u);
  }
  return out;
}

Eigen::VectorXd max_departure(const LinearizedBin& b, const SplineFit& fit) {
  Eigen::VectorXd out = Eigen::VectorXd::Zero(b.x0.size());
  for (double f : {0.0, 0.5, 1.0}) out = out.cwiseMax((fit.at(b.t0 + f * b.length) - b.x0).cwiseAbs());
  return out;
}

}  // namespace fgmcal::spline

namespace fgmcal::spline {
namespace {

constexpr char kBinsMagic[8] = {'F', 'G', 'M', 'B', 'I', 'N', 'S', '1'};
constexpr std::uint32_t kBinsFormat = 1;

struct BinsHeader {
  char magic[8];
  std::uint32_t format, parameters, components, count;
  std::int64_t tag;
  double tau;
};

// Doubles of one bin in the file: 7 scalars, 5 counts, x0, 28 matrices, 8 vectors.
std::size_t bin_doubles(std::size_t p) { return 12 + p + 28 * p * p + 8 * p; }

BinsHeader bins_header(const paged::File& f, const std::string& path) {
  BinsHeader h{};
  struct stat st{};
  if (::fstat(f.fd(), &st) != 0) throw std::runtime_error(path + ": cannot be read: " + std::strerror(errno));
  const auto octets = static_cast<std::uint64_t>(st.st_size);
  if (octets < sizeof h) throw std::runtime_error(path + ": not a file of linearized bins");
  f.read_at(&h, sizeof h, 0);
  if (std::memcmp(h.magic, kBinsMagic, sizeof h.magic) != 0) throw std::runtime_error(path + ": not a file of linearized bins");
  if (h.format != kBinsFormat)
    throw std::runtime_error(path + ": format " + std::to_string(h.format) + ", this program reads format " +
                             std::to_string(kBinsFormat));
  if (h.parameters == 0 || h.parameters > 64 || h.components == 0 || h.components > 16)
    throw std::runtime_error(path + ": " + std::to_string(h.parameters) + " parameters and " + std::to_string(h.components) +
                             " components: not a file of this program");
  const std::uint64_t want = sizeof h + std::uint64_t{h.count} * bin_doubles(h.parameters) * sizeof(double);
  if (octets != want)
    throw std::runtime_error(path + ": " + std::to_string(octets) + " octets, the header's " + std::to_string(h.count) +
                             " bins need " + std::to_string(want));
  return h;
}

}  // namespace

void write_bins(const std::string& path, long tag, double tau, const std::vector<LinearizedBin>& bins) {
  const std::size_t p = bins.empty() ? 1 : static_cast<std::size_t>(bins.front().x0.size());
  BinsHeader h{};
  std::memcpy(h.magic, kBinsMagic, sizeof h.magic);
  h.format = kBinsFormat;
  h.parameters = static_cast<std::uint32_t>(p);
  h.components = static_cast<std::uint32_t>(bins.empty() ? 1 : bins.front().components);
  h.count = static_cast<std::uint32_t>(bins.size());
  h.tag = tag;
  h.tau = tau;
  files::AtomicFile f(path);
  f.write(&h, sizeof h);
  std::vector<double> v;
  for (const LinearizedBin& b : bins) {
    if (static_cast<std::size_t>(b.x0.size()) != p || b.components != static_cast<int>(h.components))
      throw std::invalid_argument(path + ": bins of different parameter or component counts");
    v.clear();
    for (double x : {b.t0, b.length, b.sigma, b.wyy, b.yy, b.magnitude_min, b.magnitude_max}) v.push_back(x);
    for (std::size_t c : {b.items, b.used, b.rejected_invalid, b.rejected_outliers, b.downweighted})
      v.push_back(static_cast<double>(c));  // counts below 2^53: exact
    v.insert(v.end(), b.x0.data(), b.x0.data() + p);
    for (const auto* set : {&b.N, &b.A, &b.B, &b.U})
      for (const Eigen::MatrixXd& m : *set) v.insert(v.end(), m.data(), m.data() + p * p);
    for (const auto* set : {&b.n, &b.u})
      for (const Eigen::VectorXd& m : *set) v.insert(v.end(), m.data(), m.data() + p);
    f.write(v.data(), v.size() * sizeof(double));
  }
  f.commit();
}

long read_bins_tag(const std::string& path) { return static_cast<long>(bins_header(paged::File::open(path), path).tag); }

std::vector<LinearizedBin> read_bins(const std::string& path, long& tag, double& tau) {
  const paged::File f = paged::File::open(path);
  const BinsHeader h = bins_header(f, path);
  const std::size_t p = h.parameters, per = bin_doubles(p);
  std::vector<double> v(per * h.count);
  if (!v.empty()) f.read_at(v.data(), v.size() * sizeof(double), sizeof h);
  std::vector<LinearizedBin> bins(h.count);
  for (std::size_t k = 0; k < bins.size(); ++k) {
    const double* d = v.data() + k * per;
    LinearizedBin& b = bins[k];
    b.t0 = d[0];
    b.length = d[1];
    b.sigma = d[2];
    b.wyy = d[3];
    b.yy = d[4];
    b.magnitude_min = d[5];
    b.magnitude_max = d[6];
    b.items = static_cast<std::size_t>(d[7]);
    b.used = static_cast<std::size_t>(d[8]);
    b.rejected_invalid = static_cast<std::size_t>(d[9]);
    b.rejected_outliers = static_cast<std::size_t>(d[10]);
    b.downweighted = static_cast<std::size_t>(d[11]);
    b.components = static_cast<int>(h.components);
    d += 12;
    b.x0 = Eigen::Map<const Eigen::VectorXd>(d, static_cast<Eigen::Index>(p));
    d += p;
    for (auto* set : {&b.N, &b.A, &b.B, &b.U})
      for (Eigen::MatrixXd& m : *set) {
        m = Eigen::Map<const Eigen::MatrixXd>(d, static_cast<Eigen::Index>(p), static_cast<Eigen::Index>(p));
        d += p * p;
      }
    for (auto* set : {&b.n, &b.u})
      for (Eigen::VectorXd& m : *set) {
        m = Eigen::Map<const Eigen::VectorXd>(d, static_cast<Eigen::Index>(p));
        d += p;
      }
    if (!(b.length > 0.0)) throw std::runtime_error(path + ": bin " + std::to_string(k) + " has no length");
  }
  tag = static_cast<long>(h.tag);
  tau = h.tau;
  return bins;
}

}  // namespace fgmcal::spline
