// The Euler angles as B-splines in time (see euler_spline.hpp); the fit is
// fit_spline's (fit.hpp), three residuals per sample.
#include "fgmcal/spline/euler_spline.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "fgmcal/core/files.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/paged.hpp"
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
    const auto [c, row] = s_.columns(i);
    return c->a[row].allFinite() && c->b[row].allFinite() && (!s_.external() || c->g[row].allFinite());
  }
  void evaluate(std::size_t i, const double* x, double* r, double* J) const override {
    const auto [c, row] = s_.columns(i);
    const std::array<double, 3> e{x[0], x[1], x[2]};
    const euler::Mat3 R = rotation::dcm_from_euler323(e);
    euler::Vec3 ai = c->a[row];
    if (s_.external()) ai += c->g[row] * Eigen::Map<const Eigen::Matrix<double, 6, 1>>(x + 3);
    const euler::Vec3 res = c->b[row] - R * ai;
    for (int k = 0; k < 3; ++k) r[k] = res[k];
    if (!J) return;
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> Jm(J, 3, p_);
    const auto D = rotation::dcm_euler323_partials(e);
    for (int k = 0; k < 3; ++k) Jm.col(k) = -(D[k] * ai);
    if (s_.external()) Jm.rightCols(6) = -(R * c->g[row]);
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

// A part of the columns: in memory, or in a file of write() read back a page at a time.
struct EulerColumns::Part {
  const std::uint64_t id = paged::new_source_id();  ///< the key of the threads' pages
  Columns c;                                        ///< the columns while in memory
  paged::File file;                                 ///< the file, for a part read from one
  std::size_t n = 0;                                ///< samples in the file
  bool external = false;
  [[nodiscard]] bool in_file() const { return file.is_open(); }
  [[nodiscard]] std::uint64_t column(int k) const {  // octet offset of column k (t, a, b, g) in the file
    const std::uint64_t per[3] = {sizeof(double), sizeof(euler::Vec3), sizeof(euler::Vec3)};
    std::uint64_t at = sizeof(ColumnsHeader);
    for (int j = 0; j < k; ++j) at += per[j] * n;
    return at;
  }
};

namespace {
thread_local paged::Page<EulerColumns::Columns> tl_page;  // the page of file samples this thread read last

void load_rows(const EulerColumns::Part& p, std::size_t lo, std::size_t hi, EulerColumns::Columns& c) {
  p.file.read_rows(c.t, p.column(0), lo, hi - lo);
  p.file.read_rows(c.a, p.column(1), lo, hi - lo);
  p.file.read_rows(c.b, p.column(2), lo, hi - lo);
  if (p.external) {
    p.file.read_rows(c.g, p.column(3), lo, hi - lo);
  } else {
    c.g.clear();
  }
}
}  // namespace

std::pair<const EulerColumns::Columns*, std::size_t> EulerColumns::columns(std::size_t i) const {
  const auto [kp, k] = paged::locate(ends_, i);
  const Part& p = *parts_[kp];
  if (!p.in_file()) return {&p.c, k};
  const std::size_t row = tl_page.hold(p.id, k, p.n, [&](std::size_t lo, std::size_t hi, Columns& c) { load_rows(p, lo, hi, c); });
  return {&tl_page.c, row};
}

EulerColumns::Columns& EulerColumns::writable() {
  if (parts_.empty() || parts_.back().use_count() > 1 || parts_.back()->in_file()) {
    parts_.push_back(std::make_shared<Part>());
    parts_.back()->external = external_;
    ends_.push_back(size());
  }
  return parts_.back()->c;
}

std::size_t EulerColumns::samples_in_memory() const {
  std::size_t n = 0;
  for (std::size_t k = 0; k < parts_.size(); ++k)
    if (!parts_[k]->in_file()) n += ends_[k] - paged::part_begin(ends_, k);
  return n;
}

void EulerColumns::append_selected(const std::vector<euler::VectorSample>& s) {
  for (const auto& x : s) {
    if (x.flags != 0 || (external_ && !std::isfinite(x.dst))) continue;
    if (size() > 0 && x.t < t(size() - 1)) throw std::invalid_argument("Euler spline samples: times must not decrease");
    Columns& c = writable();
    c.t.push_back(x.t);
    c.a.push_back(x.dcm_asc_itrf * x.b_model_itrf);
    c.b.push_back(x.b_fgm);
    if (external_) c.g.push_back(x.dcm_asc_itrf * euler::external_design(x.dst, x.r_itrf_m, q1_));
    ++ends_.back();
  }
}

void EulerColumns::append(const EulerColumns& o) {
  if (o.external_ != external_ || o.q1_ != q1_) throw std::invalid_argument("Euler spline samples: different options");
  if (o.size() == 0) return;
  if (size() > 0 && o.t(0) < t(size() - 1)) throw std::invalid_argument("Euler spline samples: times must not decrease");
  const std::size_t base = size();
  for (std::size_t k = 0; k < o.parts_.size(); ++k) {
    if (o.ends_[k] == paged::part_begin(o.ends_, k)) continue;
    parts_.push_back(o.parts_[k]);
    ends_.push_back(base + o.ends_[k]);
  }
}

void EulerColumns::write(const std::string& path, long tag) const {
  ColumnsHeader h{};
  std::memcpy(h.magic, kColumnsMagic, sizeof h.magic);
  h.format = kColumnsFormat;
  h.external = external_ ? 1 : 0;
  h.q1 = q1_;
  h.tag = tag;
  h.n = size();
  files::AtomicFile f(path);
  f.write(&h, sizeof h);
  // Each column in runs of consecutive samples held together (a part in memory, a page).
  auto column = [&](auto member) {
    for (std::size_t i = 0; i < size();) {
      const auto [c, k] = columns(i);
      const auto& v = (*c).*member;
      const std::size_t part_end = ends_[paged::locate(ends_, i).first];
      const std::size_t run = std::min(v.size() - k, part_end - i);
      f.write(v.data() + k, run * sizeof(v[0]));
      i += run;
    }
  };
  column(&Columns::t);
  column(&Columns::a);
  column(&Columns::b);
  if (external_) column(&Columns::g);
  f.commit();
}

namespace {
// The header of a file of EulerColumns::write, checked against the file's length.
ColumnsHeader read_header(const paged::File& f, const std::string& path) {
  ColumnsHeader h{};
  struct stat st{};
  if (::fstat(f.fd(), &st) != 0) throw std::runtime_error(path + ": cannot be read: " + std::strerror(errno));
  const auto octets = static_cast<std::uint64_t>(st.st_size);
  if (octets < sizeof h) throw std::runtime_error(path + ": not a file of Euler spline samples");
  f.read_at(&h, sizeof h, 0);
  if (std::memcmp(h.magic, kColumnsMagic, sizeof h.magic) != 0)
    throw std::runtime_error(path + ": not a file of Euler spline samples");
  if (h.format != kColumnsFormat)
    throw std::runtime_error(path + ": format " + std::to_string(h.format) + ", this program reads format " +
                             std::to_string(kColumnsFormat));
  const std::size_t per = sizeof(double) + 2 * sizeof(euler::Vec3) + (h.external ? sizeof(EulerColumns::Mat36) : 0);
  if (octets != sizeof h + h.n * per)
    throw std::runtime_error(path + ": " + std::to_string(octets) + " octets, the header's " + std::to_string(h.n) +
                             " samples need " + std::to_string(sizeof h + h.n * per));
  return h;
}
}  // namespace

long EulerColumns::read_tag(const std::string& path) {
  return static_cast<long>(read_header(paged::File::open(path), path).tag);
}

EulerColumns EulerColumns::read(const std::string& path, long& tag) {
  paged::File f = paged::File::open(path);
  const ColumnsHeader h = read_header(f, path);
  EulerColumns c(h.external != 0, h.q1);
  auto part = std::make_shared<Part>();
  part->n = h.n;
  part->external = h.external != 0;
  part->file = std::move(f);
  // The times in order, read through once a page at a time.
  std::vector<double> t;
  double last = -std::numeric_limits<double>::infinity();
  for (std::size_t lo = 0; lo < part->n; lo += paged::kPage) {
    part->file.read_rows(t, part->column(0), lo, std::min(paged::kPage, part->n - lo));
    for (std::size_t k = 0; k < t.size(); ++k) {
      if (t[k] < last) throw std::runtime_error(path + ": sample times decrease at sample " + std::to_string(lo + k));
      last = t[k];
    }
  }
  if (part->n > 0) {
    c.parts_.push_back(std::move(part));
    c.ends_.push_back(h.n);
  }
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

namespace {
// The closed-form rotation of the samples (Wahba), no external field: the fit's start.
Eigen::VectorXd wahba_start(const EulerColumns& s, int p) {
  Eigen::VectorXd x = Eigen::VectorXd::Zero(p);
  if (s.size() == 0) return x;
  euler::Mat3 profile = euler::Mat3::Zero();  // Σ b·aᵀ over up to 200 000 samples, in time order
  const std::size_t step = std::max<std::size_t>(1, s.size() / 200000);
  for (std::size_t i = 0; i < s.size(); i += step) profile += s.b(i) * s.a(i).transpose();
  const auto e0 = rotation::euler323_from_dcm(euler::wahba(profile));
  for (int k = 0; k < 3; ++k) x[k] = e0[k];
  return x;
}
}  // namespace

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
  fo.initial = wahba_start(s, model.parameters());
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


std::vector<LinearizedBin> linearize_samples(const EulerColumns& s, const euler::EulerResult& at, double t_begin,
                                             double t_end, const euler::EulerOptions& o, double bin_seconds) {
  const EulerSplineModel model(s);
  const int p = model.parameters();
  Eigen::VectorXd x0(p);
  bool have = at.usable;
  for (int k = 0; k < 3; ++k) x0[k] = at.euler_deg[k] * frames::kDegToRad;
  if (s.external())
    for (int k = 0; k < 6; ++k) x0[3 + k] = at.external_nT[k];
  if (!have || !x0.allFinite()) x0 = wahba_start(s, p);
  LinearizeOptions lo;
  lo.huber_k = o.huber_k;
  lo.bin_seconds = bin_seconds;
  std::vector<LinearizedBin> bins = linearize(model, x0, t_begin, t_end, lo);
  for (std::size_t i = 0; i < s.size(); ++i) note_magnitude(bins, s.t(i), s.b(i).norm());
  return bins;
}

double euler_linearization_bound_nT(const LinearizedBin& b, const SplineFit& fit) {
  if (b.used == 0) return 0.0;
  const Eigen::VectorXd d = max_departure(b, fit);
  const double de = d.head<3>().norm(), dp = d.size() > 3 ? d.tail(d.size() - 3).norm() : 0.0;
  return b.magnitude_max * de * de + 2.0 * de * 2.0 * dp;
}

EulerSplineResult estimate_euler_spline(const std::vector<const LinearizedBin*>& bins, bool external, double q1,
                                        double tau, double t_begin, double t_end, const EulerSplineOptions& o) {
  EulerSplineResult res;
  res.external = external;
  res.q1_induction = q1;
  res.from_bins = true;
  res.correlation_time = std::max(1.0, tau);
  if (bins.empty()) {
    res.fit.reason = "no data";
    return res;
  }
  LinearizedFitOptions fo;
  fo.min_items_per_interval = o.min_samples_per_interval;
  fo.min_items = o.euler.min_samples;
  res.fit = fit_linearized(bins, UniformCubic::over_bins(t_begin, t_end, o.knot_spacing_days * 86400.0, bins.front()->length), fo);
  if (res.fit.usable) {
    double bound = 0.0;
    for (const LinearizedBin* b : bins) bound = std::max(bound, euler_linearization_bound_nT(*b, res.fit));
    res.linearization_bound_nT = bound;
  }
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
  if (s.from_bins) {
    j["solver"] = "linear least squares of the segments' samples linearized at their fits, Huber weights of those fits";
    j["linearization_bound_nT"] = s.linearization_bound_nT;
  }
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
