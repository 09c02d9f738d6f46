// A field model made of several coefficient sets, evaluated at points and
// along tracks (see field_model.hpp).
#include "fgmcal/geomag/field_model.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>

#include "fgmcal/geomag/io.hpp"

namespace fgmcal::geomag {
namespace {
constexpr double kMaxStretchDays = 1.0 / 48.0;  // 30 min either side of the reference time
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

FieldModel::FieldModel(std::vector<ShModel> parts) {
  for (auto& p : parts) add(std::move(p));
}

FieldModel FieldModel::load(const std::vector<std::string>& paths) {
  FieldModel m;
  for (const auto& p : paths) m.add(read_model(p));
  return m;
}

void FieldModel::add(ShModel part) {
  if (part.tdep.count() != coefficient_count(part.nmax)) {
    throw std::invalid_argument("model " + part.name + ": coefficient count does not match its degree");
  }
  Window w;
  if (part.valid_from && part.valid_to) {
    w.bounded = true;
    w.from = part.mjd2000(*part.valid_from);
    w.to = part.mjd2000(*part.valid_to);
  }
  const int need = std::max(part.nmax, synth_ ? synth_->nmax() : 0);
  parts_.push_back(std::move(part));
  windows_.push_back(w);
  if (!synth_ || synth_->nmax() < need) synth_ = std::make_shared<const Synthesizer>(need);
}

int FieldModel::nmax(Source source) const {
  int n = 0;
  for (const auto& p : parts_)
    if (p.source == source) n = std::max(n, p.nmax);
  return n;
}

std::string FieldModel::describe() const {
  std::ostringstream s;
  for (std::size_t i = 0; i < parts_.size(); ++i) {
    const auto& p = parts_[i];
    s << (i ? " + " : "") << p.name << " (" << (p.source == Source::internal ? "internal" : "external") << ", n "
      << p.nmin << "-" << p.nmax << (p.is_static() ? ", static" : "") << ")";
  }
  return s.str();
}

int FieldModel::truncated_nmax(Source s, const EvalOptions& o) const {
  const int n = std::min(o.nmax, nmax(s));
  return n >= std::max(1, o.nmin) ? n : 0;
}

void FieldModel::check(std::size_t i, double t, const EvalOptions& o) const {
  if (o.extrapolate || !windows_[i].bounded) return;
  // A margin of 1e-6 d (0.1 s) absorbs the rounding of the decimal-year conversions.
  if (t < windows_[i].from - 1e-6 || t > windows_[i].to + 1e-6) parts_[i].check_validity(t);
}

void FieldModel::sum_at(Source s, double t, const EvalOptions& o, double* values, double* rates) const {
  const int nt = truncated_nmax(s, o);
  const int count = coefficient_count(nt);
  std::fill(values, values + count, 0.0);
  if (rates) std::fill(rates, rates + count, 0.0);
  std::vector<double> v, r;
  for (std::size_t i = 0; i < parts_.size(); ++i) {
    const ShModel& p = parts_[i];
    if (p.source != s) continue;
    const int lo = std::max(o.nmin, p.nmin), hi = std::min(nt, p.nmax);
    if (lo > hi) continue;
    check(i, t, o);
    v.resize(p.tdep.count());
    r.resize(p.tdep.count());
    p.coefficients(t, true, v.data(), rates ? r.data() : nullptr);
    for (int k = coefficient_index(lo, 0); k < coefficient_count(hi); ++k) {
      values[k] += v[k];
      if (rates) rates[k] += r[k];
    }
  }
}

std::vector<double> FieldModel::coefficients(Source source, double mjd2000, const EvalOptions& o) const {
  std::vector<double> v(coefficient_count(truncated_nmax(source, o)));
  sum_at(source, mjd2000, o, v.data(), nullptr);
  return v;
}

FieldRtp FieldModel::at(const FieldPoint& p, const EvalOptions& o) const {
  if (!synth_) throw std::logic_error("FieldModel: no model parts");
  thread_local SynthesisWorkspace ws;
  const std::vector<double> gi = coefficients(Source::internal, p.mjd2000, o);
  const std::vector<double> ge = coefficients(Source::external, p.mjd2000, o);
  const Expansion in{gi.data(), nullptr, std::max(1, o.nmin), truncated_nmax(Source::internal, o)};
  const Expansion ex{ge.data(), nullptr, std::max(1, o.nmin), truncated_nmax(Source::external, o)};
  return synth_->point(in, ex, p.r_km, p.theta, p.phi, ws);
}

void FieldModel::evaluate(std::span<const FieldPoint> points, std::span<FieldRtp> out, const EvalOptions& o) const {
  if (!synth_) throw std::logic_error("FieldModel: no model parts");
  if (out.size() < points.size()) throw std::invalid_argument("FieldModel::evaluate: output too small");
  SynthesisWorkspace ws;
  const int ni = truncated_nmax(Source::internal, o), ne = truncated_nmax(Source::external, o);
  std::vector<double> gi(coefficient_count(ni)), dgi(gi.size()), ge(coefficient_count(ne)), dge(ge.size());
  bool any_time_dependent = false;
  for (const auto& p : parts_) any_time_dependent |= !p.is_static();
  const Expansion in{gi.data(), any_time_dependent ? dgi.data() : nullptr, std::max(1, o.nmin), ni};
  const Expansion ex{ge.data(), any_time_dependent ? dge.data() : nullptr, std::max(1, o.nmin), ne};

  double r[kBlock], th[kBlock], ph[kBlock], dt[kBlock];
  std::size_t i = 0;
  while (i < points.size()) {
    const double t0 = points[i].mjd2000;
    sum_at(Source::internal, t0, o, gi.data(), dgi.data());
    sum_at(Source::external, t0, o, ge.data(), dge.data());
    // The stretch ends where any time-dependent part changes polynomial piece.
    double lo = t0 - kMaxStretchDays, hi = t0 + kMaxStretchDays;
    for (const auto& p : parts_) {
      if (p.is_static()) continue;
      const auto& b = p.tdep.breaks();
      const double y = p.decimal_year(t0);
      double plo = -kInf, phi_ = kInf;
      if (y < b.front()) {
        phi_ = p.mjd2000(b.front());
      } else if (y >= b.back()) {
        plo = p.mjd2000(b.back());
      } else {
        const int k = p.tdep.piece(y);
        plo = p.mjd2000(b[k]);
        phi_ = p.mjd2000(b[k + 1]);
      }
      lo = std::max(lo, plo);
      hi = std::min(hi, phi_);
    }
    std::size_t j = i;
    while (j < points.size()) {
      const double t = points[j].mjd2000;
      if (j > i && (t < lo || t >= hi)) break;
      for (std::size_t k = 0; k < parts_.size(); ++k) check(k, t, o);
      ++j;
    }
    for (std::size_t b = i; b < j; b += kBlock) {
      const int count = static_cast<int>(std::min<std::size_t>(kBlock, j - b));
      for (int q = 0; q < count; ++q) {
        const FieldPoint& fp = points[b + q];
        r[q] = fp.r_km;
        th[q] = fp.theta;
        ph[q] = fp.phi;
        dt[q] = fp.mjd2000 - t0;
      }
      synth_->block(in, ex, count, r, th, ph, dt, &out[b], ws);
    }
    i = j;
  }
}

namespace {
void rtp_to_xyz(const FieldPoint& p, const FieldRtp& b, std::array<double, 3>& xyz) {
  const double st = std::sin(p.theta), ct = std::cos(p.theta), sp = std::sin(p.phi), cp = std::cos(p.phi);
  xyz = {b.r * st * cp + b.theta * ct * cp - b.phi * sp, b.r * st * sp + b.theta * ct * sp + b.phi * cp, b.r * ct - b.theta * st};
}
}  // namespace

void FieldModel::evaluate_along_track(std::span<const FieldPoint> points, std::span<const double> t,
                                      std::span<std::array<double, 3>> xyz, double h, const EvalOptions& o) const {
  const std::size_t n = points.size();
  if (t.size() != n || xyz.size() < n) throw std::invalid_argument("FieldModel::evaluate_along_track: sizes differ");
  auto exact = [&](std::size_t a, std::size_t b) {
    std::vector<FieldRtp> rtp(b - a);
    evaluate(points.subspan(a, b - a), rtp, o);
    for (std::size_t i = a; i < b; ++i) rtp_to_xyz(points[i], rtp[i - a], xyz[i]);
  };
  if (!(h > 0.0) || n < 4) return exact(0, n);
  // Stretches without a gap longer than h; in each, nodes about h apart with both ends.
  std::vector<std::size_t> node;                             // indices of the node points, stretch after stretch
  std::vector<std::pair<std::size_t, std::size_t>> stretch;  // [first, last) point of each stretch
  std::vector<std::size_t> stretch_node;                     // its first node (and one past the last stretch's last)
  for (std::size_t a = 0; a < n;) {
    std::size_t b = a + 1;
    while (b < n && t[b] - t[b - 1] <= h && t[b] >= t[b - 1]) ++b;
    stretch.emplace_back(a, b);
    stretch_node.push_back(node.size());
    node.push_back(a);
    for (std::size_t i = a + 1; i < b; ++i) {
      if (i + 1 == b && t[i] - t[node.back()] < 0.5 * h && node.back() != a) {
        node.back() = i;  // the end replaces a node too close to it (nodes stay about h apart)
      } else if (t[i] - t[node.back()] >= h || i + 1 == b) {
        node.push_back(i);
      }
    }
    a = b;
  }
  stretch_node.push_back(node.size());
  std::vector<FieldPoint> np(node.size());
  for (std::size_t k = 0; k < node.size(); ++k) np[k] = points[node[k]];
  std::vector<FieldRtp> nb(node.size());
  evaluate(np, nb, o);
  std::vector<std::array<double, 3>> nx(node.size());  // node values, Earth-fixed Cartesian
  for (std::size_t k = 0; k < node.size(); ++k) rtp_to_xyz(np[k], nb[k], nx[k]);
  for (std::size_t s = 0; s < stretch.size(); ++s) {
    const auto [a, b] = stretch[s];
    const std::size_t n0 = stretch_node[s], m = stretch_node[s + 1] - n0;
    if (m < 4) {  // too short to interpolate: exact
      exact(a, b);
      continue;
    }
    std::size_t j = 0, q_at = static_cast<std::size_t>(-1);  // the point's node interval [j, j+1]; the nodes in use
    double x[4] = {0.0, 0.0, 0.0, 0.0}, den[4] = {1.0, 1.0, 1.0, 1.0};  // set at the first point (q_at starts invalid)
    for (std::size_t i = a; i < b; ++i) {
      while (j + 2 < m && node[n0 + j + 1] <= i) ++j;
      if (node[n0 + j] == i) {  // a node: its exact value
        xyz[i] = nx[n0 + j];
        continue;
      }
      const std::size_t q = std::min(j == 0 ? 0 : j - 1, m - 4);  // the four nodes q..q+3 around the interval
      if (q != q_at) {  // Lagrange denominators, once per set of nodes
        q_at = q;
        for (int k = 0; k < 4; ++k) x[k] = t[node[n0 + q + static_cast<std::size_t>(k)]];
        for (int k = 0; k < 4; ++k) {
          den[k] = 1.0;
          for (int u = 0; u < 4; ++u)
            if (u != k) den[k] *= x[k] - x[u];
        }
      }
      const double d0 = t[i] - x[0], d1 = t[i] - x[1], d2 = t[i] - x[2], d3 = t[i] - x[3];
      const double w[4] = {d1 * d2 * d3 / den[0], d0 * d2 * d3 / den[1], d0 * d1 * d3 / den[2], d0 * d1 * d2 / den[3]};
      std::array<double, 3> v{0.0, 0.0, 0.0};
      for (int k = 0; k < 4; ++k) {
        const auto& nk = nx[n0 + q + static_cast<std::size_t>(k)];
        v[0] += w[k] * nk[0];
        v[1] += w[k] * nk[1];
        v[2] += w[k] * nk[2];
      }
      xyz[i] = v;
    }
  }
}

void FieldModel::evaluate_along_track(std::span<const FieldPoint> points, std::span<const double> t, std::span<FieldRtp> out,
                                      double h, const EvalOptions& o) const {
  if (out.size() < points.size()) throw std::invalid_argument("FieldModel::evaluate_along_track: output too small");
  std::vector<std::array<double, 3>> xyz(points.size());
  evaluate_along_track(points, t, xyz, h, o);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const FieldPoint& p = points[i];
    const double st = std::sin(p.theta), ct = std::cos(p.theta), sp = std::sin(p.phi), cp = std::cos(p.phi);
    const auto& v = xyz[i];
    out[i] = {st * cp * v[0] + st * sp * v[1] + ct * v[2], ct * cp * v[0] + ct * sp * v[1] - st * v[2], -sp * v[0] + cp * v[1]};
  }
}

}  // namespace fgmcal::geomag
