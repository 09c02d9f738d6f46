// Scale estimates and the Huber-weighted normal equations (see huber.hpp).
#include <Eigen/Dense>
#include <algorithm>
#include <limits>

#include "fgmcal/robust/huber.hpp"

namespace fgmcal::robust {

double median_inplace(std::vector<double>& v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

double mad_sigma(std::span<const double> r, std::vector<double>& scratch) {
  scratch.assign(r.begin(), r.end());
  const double med = median_inplace(scratch);
  for (auto& x : scratch) x = std::abs(x - med);
  return 1.4826 * median_inplace(scratch);
}

double mad_sigma(std::span<const double> r) {
  std::vector<double> scratch;
  return mad_sigma(r, scratch);
}

void HuberNormal::reset(int parameters, bool sandwich) {
  p_ = parameters;
  sandwich_ = sandwich;
  A_.setZero(p_, p_);
  g_.setZero(p_);
  if (sandwich_) {
    B_.setZero(p_, p_);
    Ap_.setZero(p_, p_);
  }
  m_ = 0;
  rows_.resize(static_cast<std::size_t>(kBlock) * static_cast<std::size_t>(p_));
  w_.resize(kBlock);
  wr_.resize(kBlock);
  psi2_.resize(kBlock);
  inside_.resize(kBlock);
}

// A += Jᵀ diag(w) J, g += Jᵀ (w r), and the sandwich sums, over the block's rows.
void HuberNormal::flush() {
  if (m_ == 0) return;
  const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> J(rows_.data(), m_, p_);
  scaled_.noalias() = w_.head(m_).asDiagonal() * J;
  A_.noalias() += J.transpose() * scaled_;
  g_.noalias() += J.transpose() * wr_.head(m_);
  if (sandwich_) {
    scaled_.noalias() = psi2_.head(m_).asDiagonal() * J;
    B_.noalias() += J.transpose() * scaled_;
    scaled_.noalias() = inside_.head(m_).asDiagonal() * J;
    Ap_.noalias() += J.transpose() * scaled_;
  }
  m_ = 0;
}

void HuberNormal::finish() {
  flush();
  A_.triangularView<Eigen::StrictlyUpper>() = A_.transpose();
  if (sandwich_) {
    B_.triangularView<Eigen::StrictlyUpper>() = B_.transpose();
    Ap_.triangularView<Eigen::StrictlyUpper>() = Ap_.transpose();
  }
}

Eigen::VectorXd HuberNormal::step() const { return A_.ldlt().solve(-g_); }

Eigen::VectorXd HuberNormal::parameter_sigma(double sigma) const {
  return (sigma * sigma * A_.ldlt().solve(Eigen::MatrixXd::Identity(p_, p_)).diagonal()).cwiseSqrt();
}

bool HuberNormal::step_small(const Eigen::VectorXd& dx, double sigma, double fraction) const {
  const Eigen::VectorXd sd = parameter_sigma(sigma);
  return (dx.cwiseAbs().array() / sd.array().max(1e-300)).maxCoeff() < fraction;
}

Eigen::MatrixXd HuberNormal::sandwich_covariance(double m) const {
  const Eigen::MatrixXd Ai = Ap_.ldlt().solve(Eigen::MatrixXd::Identity(p_, p_));
  return (m / (m - p_)) * Ai * B_ * Ai;
}

double HuberNormal::scaled_condition() const {
  const Eigen::VectorXd d = A_.diagonal().cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd As = d.asDiagonal() * A_ * d.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(As, Eigen::EigenvaluesOnly);
  const double lmin = es.eigenvalues().minCoeff(), lmax = es.eigenvalues().maxCoeff();
  return lmin > 0.0 ? lmax / lmin : std::numeric_limits<double>::infinity();
}

}  // namespace fgmcal::robust
