// The Euler angles as B-splines in time (see euler_spline.hpp); the fit is
// fit_spline's (fit.hpp), three residuals per sample.
#include "fgmcal/spline/euler_spline.hpp"

#include <cmath>
#include <cstring>
#include <fstream>
#include <stdexcept>

#include "fgmcal/core/files.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/parallel.hpp"
#include "fgmcal/core/rotation.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/robust/stats.hpp"

namespace fgmcal::spline {
namespace {

constexpr double kArcsecPerRad = frames::kRadToDeg * 3600.0;

// Residuals b − R(ε)(a + M p), M = R(q)·C2Tᵀ·G; Jacobian −∂R/∂ε_k (a + M p) and −R M.
class EulerSplineModel final : public SplineModel {
 public:
  explicit EulerSplineModel(const EulerColumns& s) : s_(s), p_(s.external() ? 9 : 3) {}
  [[nodiscard]] int parameters() const override { return p_; }
  [[nodiscard]] int components() const override { return 3; }
  [[nodiscard]] std::size_t size() const override { return s_.size(); }
  [[nodiscard]] double time(std::size_t i) const override { return s_.t(i); }
  [[nodiscard]] bool valid(std::size_t i) const override {
    return s_.a(i).allFinite() && s_.b(i).allFinite() && (!s_.external() || s_.g(i).allFinite());
  }
  void evaluate(std::size_t i, const double* x, double* r, double* J) const override {
    const std::array<double, 3> e{x[0], x[1], x[2]};
    const euler::Mat3 R = rotation::dcm_from_euler323(e);
    euler::Vec3 ai = s_.a(i);
    if (s_.external()) ai += s_.g(i) * Eigen::Map<const Eigen::Matrix<double, 6, 1>>(x + 3);
    const euler::Vec3 res = s_.b(i) - R * ai;
    for (int k = 0; k < 3; ++k) r[k] = res[k];
    if (!J) return;
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> Jm(J, 3, p_);
    const auto D = rotation::dcm_euler323_partials(e);
    for (int k = 0; k < 3; ++k) Jm.col(k) = -(D[k] * ai);
    if (s_.external()) Jm.rightCols(6) = -(R * s_.g(i));
  }

 private:
  const EulerColumns& s_;
  int p_;
};

std::vector<std::string> parameter_names(bool external) {
  std::vector<std::string> n = {"alpha", "beta", "gamma"};
  if (external)
    for (const char* k : {"q10", "q11", "s11", "q10_dst", "q11_dst", "s11_dst"}) n.emplace_back(k);
  return n;
}

// Internal → reported units: angles in degrees, external terms in nT.
Eigen::VectorXd reported_units(bool external) {
  Eigen::VectorXd u = Eigen::VectorXd::Ones(external ? 9 : 3);
  u.head<3>().setConstant(frames::kRadToDeg);
  return u;
}

std::string iso(double mjd2000) { return time::TaiTime::from_mjd2000_utc(mjd2000).iso_utc(0); }

}  // namespace

void EulerColumns::append_selected(const std::vector<euler::VectorSample>& s) {
  for (const auto& x : s) {
    if (x.flags != 0 || (external_ && !std::isfinite(x.dst))) continue;
    if (!t_.empty() && x.t < t_.back()) throw std::invalid_argument("Euler spline samples: times must not decrease");
    t_.push_back(x.t);
    a_.push_back(x.dcm_asc_itrf * x.b_model_itrf);
    b_.push_back(x.b_fgm);
    if (external_) g_.push_back(x.dcm_asc_itrf * euler::external_design(x.dst, x.r_itrf_m, q1_));
  }
}

void EulerColumns::append(const EulerColumns& o) {
  if (o.external_ != external_ || o.q1_ != q1_) throw std::invalid_argument("Euler spline samples: different options");
  if (o.t_.empty()) return;
  if (!t_.empty() && o.t_.front() < t_.back()) throw std::invalid_argument("Euler spline samples: times must not decrease");
  t_.insert(t_.end(), o.t_.begin(), o.t_.end());
  a_.insert(a_.end(), o.a_.begin(), o.a_.end());
  b_.insert(b_.end(), o.b_.begin(), o.b_.end());
  g_.insert(g_.end(), o.g_.begin(), o.g_.end());
}

namespace {
constexpr char kColumnsMagic[16] = "FGMCAL-EULERCOL";  // with its terminating zero: 16 octets
constexpr std::uint32_t kColumnsFormat = 1;
struct ColumnsHeader {
  char magic[16];
  std::uint32_t format, external;
  double q1;
  std::int64_t tag;
  std::uint64_t n;
};
}  // namespace

void EulerColumns::write(const std::string& path, long tag) const {
  ColumnsHeader h{};
  std::memcpy(h.magic, kColumnsMagic, sizeof h.magic);
  h.format = kColumnsFormat;
  h.external = external_ ? 1 : 0;
  h.q1 = q1_;
  h.tag = tag;
  h.n = t_.size();
  files::AtomicFile f(path);
  f.write(&h, sizeof h);
  f.write(t_.data(), t_.size() * sizeof(double));
  f.write(a_.data(), a_.size() * sizeof(euler::Vec3));
  f.write(b_.data(), b_.size() * sizeof(euler::Vec3));
  if (external_) f.write(g_.data(), g_.size() * sizeof(Eigen::Matrix<double, 3, 6>));
  f.commit();
}

namespace {
ColumnsHeader read_header(std::ifstream& in, const std::string& path) {
  if (!in) throw std::runtime_error(path + ": cannot be opened");
  ColumnsHeader h{};
  in.read(reinterpret_cast<char*>(&h), sizeof h);
  if (!in || std::memcmp(h.magic, kColumnsMagic, sizeof h.magic) != 0)
    throw std::runtime_error(path + ": not a file of Euler spline samples");
  if (h.format != kColumnsFormat)
    throw std::runtime_error(path + ": format " + std::to_string(h.format) + ", this program reads format " +
                             std::to_string(kColumnsFormat));
  const std::size_t per = sizeof(double) + 2 * sizeof(euler::Vec3) + (h.external ? sizeof(Eigen::Matrix<double, 3, 6>) : 0);
  in.seekg(0, std::ios::end);
  const auto octets = static_cast<std::uint64_t>(in.tellg());
  if (octets != sizeof h + h.n * per)
    throw std::runtime_error(path + ": " + std::to_string(octets) + " octets, the header's " + std::to_string(h.n) +
                             " samples need " + std::to_string(sizeof h + h.n * per));
  return h;
}
}  // namespace

long EulerColumns::read_tag(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return static_cast<long>(read_header(in, path).tag);
}

EulerColumns EulerColumns::read(const std::string& path, long& tag) {
  std::ifstream in(path, std::ios::binary);
  const ColumnsHeader h = read_header(in, path);
  in.seekg(sizeof h);
  EulerColumns c(h.external != 0, h.q1);
  c.t_.resize(h.n);
  c.a_.resize(h.n);
  c.b_.resize(h.n);
  in.read(reinterpret_cast<char*>(c.t_.data()), static_cast<std::streamsize>(h.n * sizeof(double)));
  in.read(reinterpret_cast<char*>(c.a_.data()), static_cast<std::streamsize>(h.n * sizeof(euler::Vec3)));
  in.read(reinterpret_cast<char*>(c.b_.data()), static_cast<std::streamsize>(h.n * sizeof(euler::Vec3)));
  if (c.external_) {
    c.g_.resize(h.n);
    in.read(reinterpret_cast<char*>(c.g_.data()), static_cast<std::streamsize>(h.n * sizeof(Eigen::Matrix<double, 3, 6>)));
  }
  if (!in) throw std::runtime_error(path + ": cut short");
  for (std::size_t i = 1; i < c.t_.size(); ++i)
    if (c.t_[i] < c.t_[i - 1]) throw std::runtime_error(path + ": sample times decrease at sample " + std::to_string(i));
  tag = static_cast<long>(h.tag);
  return c;
}

euler::EulerResult EulerSplineResult::at(double t) const {
  euler::EulerResult r;
  r.usable = fit.usable;
  r.converged = fit.converged;
  r.reason = fit.reason;
  if (!fit.usable) return r;
  const Eigen::VectorXd x = fit.at(t);
  const Eigen::MatrixXd cov = fit.covariance_at(t);
  r.covariance = cov;
  const auto canonical = rotation::euler323_from_dcm(rotation::dcm_from_euler323({x[0], x[1], x[2]}));
  for (int k = 0; k < 3; ++k) {
    r.euler_deg[k] = canonical[k] * frames::kRadToDeg;
    r.sigma_arcsec[k] = std::sqrt(std::max(cov(k, k), 0.0)) * kArcsecPerRad;
    r.sigma_correlated_arcsec[k] = r.sigma_arcsec[k] * std::sqrt(correlation_time);
  }
  if (external) {
    for (int k = 0; k < 6; ++k) {
      r.external_nT[k] = x[3 + k];
      r.external_sigma_nT[k] = std::sqrt(std::max(cov(3 + k, 3 + k), 0.0)) * std::sqrt(correlation_time);
    }
  }
  r.correlation_time = correlation_time;
  r.robust_sigma_nT = fit.robust_sigma;
  r.iterations = fit.solver_iterations;
  return r;
}

EulerSplineResult estimate_euler_spline(const EulerColumns& s, double t_begin, double t_end,
                                        const EulerSplineOptions& o) {
  EulerSplineResult res;
  res.external = s.external();
  res.q1_induction = s.q1_induction();
  const EulerSplineModel model(s);
  SplineFitOptions fo;
  fo.huber_k = o.euler.huber_k;
  fo.threads = o.threads;
  fo.min_items_per_interval = o.min_samples_per_interval;
  fo.min_items = o.euler.min_samples;
  // Start: the closed-form rotation of the whole period (Wahba), no external field.
  fo.initial = Eigen::VectorXd::Zero(model.parameters());
  if (s.size() > 0) {
    std::vector<euler::Vec3> a, b;
    const std::size_t step = std::max<std::size_t>(1, s.size() / 200000);
    for (std::size_t i = 0; i < s.size(); i += step) {
      a.push_back(s.a(i));
      b.push_back(s.b(i));
    }
    const auto e0 = rotation::euler323_from_dcm(euler::wahba(a, b));
    for (int k = 0; k < 3; ++k) fo.initial[k] = e0[k];
  }
  res.fit = fit_spline(model, UniformCubic::over(t_begin, t_end, o.knot_spacing_days * 86400.0), fo);
  if (!res.fit.usable) return res;
  // τ of the residuals along the track, per chunk of consecutive samples and axis, weighted by length.
  const std::size_t n = s.size(), chunk = 65536;
  const std::size_t nch = (n + chunk - 1) / chunk;
  std::vector<double> tau_sum(nch, 0.0), weight(nch, 0.0);
  parallel::for_each_index(nch, o.threads, [&](std::size_t c) {
    std::vector<double> t, r;
    for (int k = 0; k < 3; ++k) {
      t.clear();
      r.clear();
      for (std::size_t i = c * chunk; i < std::min(n, (c + 1) * chunk); ++i) {
        if (res.fit.rejected[i] != 0) continue;
        t.push_back(s.t(i));
        r.push_back(res.fit.residual[3 * i + k]);
      }
      if (t.size() < 20) continue;
      tau_sum[c] += robust::correlation_time(t, r) * static_cast<double>(t.size());
      weight[c] += static_cast<double>(t.size());
    }
  });
  double ts = 0.0, ws = 0.0;
  for (std::size_t c = 0; c < nch; ++c) {
    ts += tau_sum[c];
    ws += weight[c];
  }
  res.correlation_time = ws > 0.0 ? std::max(1.0, ts / ws) : 1.0;
  return res;
}

EulerSplineResult read_euler_spline_json(const nlohmann::json& j) {
  EulerSplineResult s;
  try {
    s.external = j.at("external").get<std::string>() == "dst";
    s.q1_induction = j.at("q1_induction").get<double>();
    s.correlation_time = j.at("correlation_time_samples").get<double>();
    s.fit = read_fit_json(j, parameter_names(s.external), reported_units(s.external));
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string("Euler spline: ") + e.what());
  }
  return s;
}

nlohmann::json euler_spline_json(const EulerSplineResult& s, const std::vector<std::array<double, 2>>& segments,
                                 double knot_spacing_days_requested) {
  nlohmann::json j = fit_json(s.fit, parameter_names(s.external), reported_units(s.external));
  j["knot_spacing_days_requested"] = knot_spacing_days_requested;
  j["residual_unit"] = "nT";
  j["correlation_time_samples"] = s.correlation_time;
  j["external"] = s.external ? "dst" : "none";
  j["q1_induction"] = s.q1_induction;
  j["sigma_note"] = "sigma_arcsec: formal (independent residuals); sigma_correlated_arcsec: times sqrt(tau)";
  nlohmann::json segs = nlohmann::json::array();
  for (const auto& [a, b] : segments) {
    const double t = 0.5 * (time::TaiTime::from_mjd2000_utc(a).seconds_since_1958() +
                            time::TaiTime::from_mjd2000_utc(b).seconds_since_1958());
    const euler::EulerResult r = s.at(t);
    nlohmann::json g = {{"start_utc", iso(a)}, {"end_utc", iso(b)}, {"usable", r.usable}, {"converged", r.converged}};
    if (r.usable) {
      g["euler_deg"] = r.euler_deg;
      g["sigma_arcsec"] = r.sigma_arcsec;
      g["sigma_correlated_arcsec"] = r.sigma_correlated_arcsec;
      g["correlation_time_samples"] = r.correlation_time;
      if (s.external) {
        g["external_nT"] = {{"q10", r.external_nT[0]}, {"q11", r.external_nT[1]}, {"s11", r.external_nT[2]},
                            {"q10_dst", r.external_nT[3]}, {"q11_dst", r.external_nT[4]}, {"s11_dst", r.external_nT[5]}};
      }
    } else {
      g["reason"] = r.reason;
      g["euler_deg"] = nullptr;
    }
    segs.push_back(g);
  }
  j["segments"] = segs;
  return j;
}

}  // namespace fgmcal::spline
