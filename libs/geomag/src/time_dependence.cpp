// Time dependence of Gauss coefficients: piecewise polynomials, built from
// the B-spline samples of an SHC file as ICD §5 describes.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "fgmcal/core/time.hpp"
#include "fgmcal/geomag/model.hpp"

namespace fgmcal::geomag {
namespace {

// B-spline basis functions of `order` at x over `knots` (Cox–de Boor, as in
// Piegl & Tiller, "The NURBS Book", algorithm A2.2). Returns the index of the
// first non-zero function; `out` receives `order` values.
int bspline_basis(const std::vector<double>& knots, int order, double x, std::vector<double>& out) {
  const int p = order - 1;
  const int nbasis = static_cast<int>(knots.size()) - order;
  // Span i with knots[i] <= x < knots[i+1], clamped so that x = last knot uses the last span.
  int span = static_cast<int>(std::upper_bound(knots.begin(), knots.end(), x) - knots.begin()) - 1;
  span = std::clamp(span, p, nbasis - 1);
  out.assign(order, 0.0);
  std::vector<double> left(order), right(order);
  out[0] = 1.0;
  for (int j = 1; j <= p; ++j) {
    left[j] = x - knots[span + 1 - j];
    right[j] = knots[span + j] - x;
    double saved = 0.0;
    for (int r = 0; r < j; ++r) {
      const double denom = right[r + 1] + left[j - r];
      const double temp = denom != 0.0 ? out[r] / denom : 0.0;
      out[r] = saved + right[r + 1] * temp;
      saved = left[j - r] * temp;
    }
    out[j] = saved;
  }
  return span - p;
}

}  // namespace

PiecewisePolynomial PiecewisePolynomial::constant(std::vector<double> values) {
  PiecewisePolynomial p;
  p.count_ = static_cast<int>(values.size());
  p.order_ = 1;
  p.breaks_ = {0.0};
  p.poly_ = std::move(values);
  return p;
}

PiecewisePolynomial PiecewisePolynomial::linear(double epoch, double span, std::vector<double> values,
                                                std::vector<double> rates) {
  if (values.size() != rates.size()) throw std::invalid_argument("linear: values and rates differ in size");
  PiecewisePolynomial p;
  p.count_ = static_cast<int>(values.size());
  p.order_ = 2;
  p.breaks_ = {epoch, epoch + span};
  p.poly_ = std::move(values);
  p.poly_.insert(p.poly_.end(), rates.begin(), rates.end());
  return p;
}

PiecewisePolynomial PiecewisePolynomial::from_spline_samples(const std::vector<double>& epochs,
                                                             const std::vector<double>& samples, int count,
                                                             int order, int step) {
  const int n_times = static_cast<int>(epochs.size());
  if (order < 1 || step < 1) throw std::invalid_argument("spline order and step must be positive");
  if (n_times < 2) throw std::invalid_argument("a time-dependent model needs at least two epochs");
  if ((n_times - 1) % step != 0) {
    throw std::invalid_argument("the number of epochs minus one is not a multiple of the step");
  }
  if (samples.size() != static_cast<std::size_t>(n_times) * count) throw std::invalid_argument("sample count");
  for (int i = 1; i < n_times; ++i) {
    if (!(epochs[i] > epochs[i - 1])) throw std::invalid_argument("epochs are not strictly increasing");
  }
  std::vector<double> breaks;
  for (int i = 0; i < n_times; i += step) breaks.push_back(epochs[i]);
  const int pieces = static_cast<int>(breaks.size()) - 1;

  // Knots: first and last break repeated `order` times, interior breaks once.
  std::vector<double> knots(order, breaks.front());
  knots.insert(knots.end(), breaks.begin() + 1, breaks.end() - 1);
  knots.insert(knots.end(), order, breaks.back());
  const int nbasis = static_cast<int>(knots.size()) - order;
  if (nbasis > n_times) throw std::invalid_argument("fewer epochs than B-spline coefficients");

  // Least-squares fit of the B-spline coefficients to the tabulated values.
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n_times, nbasis);
  std::vector<double> basis;
  for (int i = 0; i < n_times; ++i) {
    const int first = bspline_basis(knots, order, epochs[i], basis);
    for (int j = 0; j < order; ++j) a(i, first + j) = basis[j];
  }
  const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> y(
      samples.data(), n_times, count);
  const Eigen::MatrixXd spline = a.colPivHouseholderQr().solve(Eigen::MatrixXd(y));

  // Each piece as a polynomial in (t − b_k): sample the spline at `order`
  // points of the piece and solve the Vandermonde system (exact for a spline
  // of that order; the piece length is at most a few years, so well conditioned).
  PiecewisePolynomial p;
  p.count_ = count;
  p.order_ = order;
  p.breaks_ = breaks;
  p.poly_.assign(static_cast<std::size_t>(pieces) * order * count, 0.0);
  for (int k = 0; k < pieces; ++k) {
    const double h = breaks[k + 1] - breaks[k];
    Eigen::MatrixXd v(order, order), vals = Eigen::MatrixXd::Zero(order, count);
    for (int i = 0; i < order; ++i) {
      const double x = order == 1 ? 0.0 : h * i / (order - 1);
      // Evaluate inside the piece (nudge the right end inwards to stay in span k).
      const double t = breaks[k] + std::min(x, h * (1.0 - 1e-12));
      for (int j = 0; j < order; ++j) v(i, j) = std::pow(x, j);
      const int first = bspline_basis(knots, order, t, basis);
      for (int j = 0; j < order; ++j) vals.row(i) += basis[j] * spline.row(first + j);
    }
    const Eigen::MatrixXd c = v.fullPivLu().solve(vals);
    for (int j = 0; j < order; ++j)
      for (int m = 0; m < count; ++m) p.poly_[(static_cast<std::size_t>(k) * order + j) * count + m] = c(j, m);
  }
  return p;
}

int PiecewisePolynomial::piece(double t) const {
  if (order_ <= 1) return 0;
  const int pieces = static_cast<int>(breaks_.size()) - 1;
  const int k = static_cast<int>(std::upper_bound(breaks_.begin(), breaks_.end(), t) - breaks_.begin()) - 1;
  return std::clamp(k, 0, pieces - 1);
}

void PiecewisePolynomial::evaluate(double t, double* values, double* rates, bool linear_beyond_ends) const {
  if (order_ <= 1) {
    std::copy(poly_.begin(), poly_.end(), values);
    if (rates) std::fill(rates, rates + count_, 0.0);
    return;
  }
  double t_eval = t;
  if (linear_beyond_ends) t_eval = std::clamp(t, breaks_.front(), breaks_.back());
  const int k = piece(t_eval);
  const double x = t_eval - breaks_[k];
  const double* c = poly_.data() + static_cast<std::size_t>(k) * order_ * count_;
  for (int m = 0; m < count_; ++m) {
    double v = c[(order_ - 1) * count_ + m];
    double d = 0.0;
    for (int j = order_ - 2; j >= 0; --j) {
      d = d * x + v;  // Horner for the derivative, one step behind the value
      v = v * x + c[j * count_ + m];
    }
    values[m] = v;
    if (rates) rates[m] = d;
  }
  if (linear_beyond_ends && t != t_eval) {
    // Continue with the end slope: c(t) = c(end) + ċ(end)·(t − end).
    std::vector<double> slope(count_);
    if (!rates) {
      double* tmp = slope.data();
      for (int m = 0; m < count_; ++m) {
        double v = c[(order_ - 1) * count_ + m], d = 0.0;
        for (int j = order_ - 2; j >= 0; --j) {
          d = d * x + v;
          v = v * x + c[j * count_ + m];
        }
        tmp[m] = d;
      }
      rates = tmp;
    }
    for (int m = 0; m < count_; ++m) values[m] += rates[m] * (t - t_eval);
  }
}

double ShModel::decimal_year(double mjd2000) const {
  return years == YearConvention::calendar ? time::decimal_year_calendar_from_mjd2000(mjd2000)
                                           : time::decimal_year_365_25_from_mjd2000(mjd2000);
}

double ShModel::mjd2000(double decimal_year) const {
  return years == YearConvention::calendar ? time::mjd2000_from_decimal_year_calendar(decimal_year)
                                           : time::mjd2000_from_decimal_year_365_25(decimal_year);
}

void ShModel::check_validity(double mjd2000_utc) const {
  if (!valid_from || !valid_to) return;
  const double t = decimal_year(mjd2000_utc);
  // A margin of 1e-9 yr (30 ms) absorbs the rounding of the year conversions at the ends.
  if (t < *valid_from - 1e-9 || t > *valid_to + 1e-9) {
    throw OutsideValidity("model " + name + " is valid from " + std::to_string(*valid_from) + " to " +
                          std::to_string(*valid_to) + " (decimal years); asked for " + std::to_string(t) +
                          " (MJD2000 " + std::to_string(mjd2000_utc) + "); extrapolation not requested");
  }
}

void ShModel::coefficients(double mjd2000_utc, bool extrapolate, double* values, double* rates_per_day) const {
  if (!extrapolate) check_validity(mjd2000_utc);
  const double t = decimal_year(mjd2000_utc);
  tdep.evaluate(t, values, rates_per_day, true);
  if (rates_per_day) {
    // d/d(MJD2000) = d/dyear · dyear/dday; the calendar convention's year length varies,
    // take it at t (exact within a year, which is all a local rate is used for).
    const double days_per_year =
        years == YearConvention::days_365_25 ? 365.25 : time::days_in_year(static_cast<int>(std::floor(t)));
    for (int k = 0; k < tdep.count(); ++k) rates_per_day[k] /= days_per_year;
  }
}

std::vector<double> ShModel::coefficients(double mjd2000_utc, bool extrapolate) const {
  std::vector<double> v(coefficient_count(nmax));
  coefficients(mjd2000_utc, extrapolate, v.data(), nullptr);
  return v;
}

}  // namespace fgmcal::geomag
