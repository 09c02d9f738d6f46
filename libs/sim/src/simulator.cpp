// The day loop of the simulator: geometry and field on a 1 Hz (or slower)
// grid, instruments, packets, faults, files.
#include "fgmcal/sim/simulator.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <stdexcept>

#include "fgmcal/auxdata/preflight.hpp"
#include "fgmcal/auxdata/swarm.hpp"
#include "fgmcal/core/rotation.hpp"
#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/geomag/io.hpp"
#include "fgmcal/sim/environment.hpp"
#include "fgmcal/telemetry/packets.hpp"

namespace fgmcal::sim {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using frames::kDegToRad;
using frames::kPi;
using telemetry::Apid;
using telemetry::Packet;

constexpr double kArcsec = kPi / (180.0 * 3600.0);

std::array<double, 3> deg_to_rad(const Vec3d& d) { return {d[0] * kDegToRad, d[1] * kDegToRad, d[2] * kDegToRad}; }

// P of ICD §2 for angles u1, u2, u3 [rad].
Mat3 nonorthogonality_matrix(const Vec3d& u_deg) {
  const double s1 = std::sin(u_deg[0] * kDegToRad), c1 = std::cos(u_deg[0] * kDegToRad);
  const double s2 = std::sin(u_deg[1] * kDegToRad), s3 = std::sin(u_deg[2] * kDegToRad);
  const double w = std::sqrt(1.0 - s2 * s2 - s3 * s3);
  Mat3 p;
  p << 1.0, 0.0, 0.0, -s1, c1, 0.0, s2, s3, w;
  return p;
}

std::string date_string(double mjd2000, bool compact) {
  const time::UtcCalendar c = time::calendar_from_mjd2000(mjd2000);
  char b[16];
  std::snprintf(b, sizeof b, compact ? "%04d%02d%02d" : "%04d-%02d-%02d", c.year, c.month, c.day);
  return b;
}

// A small rotation by a vector of angles (exact, via Eigen's angle-axis).
Mat3 small_rotation(const Vec3& angles) {
  const double a = angles.norm();
  if (a == 0.0) return Mat3::Identity();
  return Eigen::AngleAxisd(a, angles / a).toRotationMatrix();
}

// One sample of the environment on the aux grid.
struct GridSample {
  time::TaiTime t;
  double mjd2000;
  Vec3 r_itrf, v_itrf;
  Mat3 dcm_asc_crf;  // true attitude
  Vec3 b_asc;        // true total field in the ASC frame [nT]
  double f_true;     // |B|
  double t_sensor, t_electronics;
  double sun_cos;  // cos of the angle between the position and the Sun
  bool eclipse;
  double local_time;
};

struct Fault {
  std::string type;
  Apid apid;
  std::string utc;
  int packets = 1;
  double length_s = 0.0;
};

class Mission {
 public:
  explicit Mission(const SimulationRequest& r) : req_(r), sc_(r.scenario) {
    if (r.days < 1) throw std::invalid_argument("--days must be at least 1");
    if (!(r.rate_hz > 0.0) || r.rate_hz > 50.0) throw std::invalid_argument("--rate must be in (0, 50] Hz");
    const double per = 1.0 / std::min(r.rate_hz, 1.0);
    if (std::abs(per - std::round(per)) > 1e-9 && r.rate_hz < 1.0) {
      throw std::invalid_argument("--rate below 1 Hz must divide a second count (1/rate a whole number of seconds)");
    }
    if (r.rate_hz > 1.0 && std::abs(r.rate_hz - std::round(r.rate_hz)) > 1e-9) {
      throw std::invalid_argument("--rate above 1 Hz must be a whole number of Hz");
    }
    start_mjd_ = time::TaiTime::parse_iso_utc(r.start_date).mjd2000_utc();
    if (start_mjd_ != std::floor(start_mjd_)) throw std::invalid_argument("--start must be a date (YYYY-MM-DD)");
    start_ = time::TaiTime::from_mjd2000_utc(start_mjd_);
    const auto model_path = [&](const std::string& f) {
      return f.find('/') == std::string::npos ? (fs::path(r.model_dir) / f).string() : f;
    };
    for (const auto& file : {sc_.field.core_model, sc_.field.static_model}) {
      geomag::ShModel m = geomag::read_model(model_path(file));
      if (!sc_.field.core_epoch.empty() && !m.is_static()) {
        // A field frozen at one epoch: the truth of a one-epoch model (no secular variation).
        const double e = time::TaiTime::parse_iso_utc(sc_.field.core_epoch).mjd2000_utc();
        m.tdep = geomag::PiecewisePolynomial::constant(m.coefficients(e));
        m.valid_from.reset();
        m.valid_to.reset();
        m.name += " at " + sc_.field.core_epoch;
      }
      field_.add(std::move(m));
    }
    eval_.nmax = sc_.field.static_nmax;
    // Fail early, with the model's own message, if the period is outside the models' validity.
    (void)field_.coefficients(geomag::Source::internal, start_mjd_);
    (void)field_.coefficients(geomag::Source::internal, start_mjd_ + r.days);
    const auto c = field_.coefficients(geomag::Source::internal, start_mjd_ + 0.5 * r.days);
    dipole_ = frames::dipole_axis(c[0], c[1], c[2]);

    orbit_ = std::make_unique<CircularOrbit>(sc_.orbit.inclination_deg, sc_.orbit.altitude_km, sc_.orbit.raan_deg,
                                             sc_.orbit.argument_of_latitude_deg, sc_.orbit.j2);
    swarm_orbit_ = std::make_unique<CircularOrbit>(sc_.swarm.inclination_deg, sc_.swarm.altitude_km,
                                                   sc_.swarm.raan_deg, 0.0, true);
    indices_ = synthesize_indices(sc_.indices, start_mjd_ - 2.0, r.days + 4, r.seed);
    dcm_asc_body_ = rotation::dcm_from_euler323(deg_to_rad(sc_.attitude.asc_mounting_euler_deg));
    dcm_fgm_asc_ = rotation::dcm_from_euler323(deg_to_rad(sc_.fgm.euler_deg));
    dcm_vfm_asc_ = rotation::dcm_from_euler323(deg_to_rad(sc_.instruments.vfm_euler_deg));
    p_ = nonorthogonality_matrix(sc_.fgm.nonorthogonality_deg);

    const auto& pf = sc_.preflight;
    truth_pre_.reference_temperature_sensor_degC = pf.reference_temperature_sensor_degC;
    truth_pre_.reference_temperature_electronics_degC = pf.reference_temperature_electronics_degC;
    for (int i = 0; i < 3; ++i) {
      truth_pre_.axes[i] = {pf.sensitivity[i], pf.offset_nT[i], pf.ks_sensor_per_degC[i], pf.ks_electronics_per_degC[i],
                            pf.ko_sensor_nT_per_degC[i], pf.ko_electronics_nT_per_degC[i]};
    }
    truth_pre_.vfm_euler_deg = sc_.instruments.vfm_euler_deg;
    file_pre_ = truth_pre_;
    for (int i = 0; i < 3; ++i) {
      file_pre_.axes[i].ks_sensor_per_degC += pf.file_error_ks_sensor_per_degC[i];
      file_pre_.axes[i].ko_sensor_nT_per_degC += pf.file_error_ko_sensor_nT_per_degC[i];
    }
  }

  SimulationSummary run(const std::function<void(int, int)>& progress) {
    const fs::path out(req_.out_dir);
    fs::create_directories(out / "telemetry");
    fs::create_directories(out / "indices");
    if (sc_.swarm.enabled) fs::create_directories(out / "swarm");
    write_indices(out / "indices");
    file_pre_.write((out / "preflight.json").string());
    std::ofstream(out / "scenario.json") << sc_.to_json().dump(2) << "\n";
    for (int d = 0; d < req_.days; ++d) {
      simulate_day(d, out);
      if (sc_.swarm.enabled) simulate_swarm_day(d, out);
      if (progress) progress(d + 1, req_.days);
    }
    write_truth(out / "truth.json");
    return summary_;
  }

 private:
  // Seconds since the start as TAI.
  double seconds_since_start(const time::TaiTime& t) const { return t.seconds_after(start_); }

  double temperature(double mean, double orbital, double seasonal, double ltan_h, double sun_angle_cos) const {
    return mean + seasonal * std::cos(2.0 * kPi * (ltan_h - 12.0) / 24.0) + orbital * sun_angle_cos;
  }

  // Local time of the ascending node [h] at dt seconds after the start.
  double ltan_h(double dt, const time::TaiTime& t) {
    // The node's right ascension against the Sun's.
    const double raan = orbit_->raan(dt);
    const Vec3 sun = sun_(t);
    double lt = 12.0 + (raan - std::atan2(sun.y(), sun.x())) * 12.0 / kPi;
    lt = std::fmod(lt, 24.0);
    return lt < 0.0 ? lt + 24.0 : lt;
  }

  void build_grid(double day_mjd, int n, double step, std::vector<GridSample>& grid, std::mt19937_64& rng) {
    grid.resize(n + 2);  // one extra sample either side for derivatives
    std::vector<geomag::FieldPoint> pts(n + 2);
    std::vector<Mat3> c2t(n + 2);
    std::vector<Vec3> r_crf(n + 2);
    const time::TaiTime t0 = time::TaiTime::from_mjd2000_utc(day_mjd);
    for (int j = 0; j < n + 2; ++j) {
      GridSample& g = grid[j];
      g.t = t0.plus_seconds((j - 1) * step);
      const time::Cuc cuc = g.t.to_cuc();
      g.t = time::TaiTime::from_cuc(cuc);  // the time tag is the time of validity
      g.mjd2000 = g.t.mjd2000_utc();
      const double dt = seconds_since_start(g.t);
      Vec3 v_crf;
      orbit_->state(dt, r_crf[j], v_crf);
      c2t[j] = c2t_(g.t);
      g.r_itrf = c2t[j] * r_crf[j];
      // v_ITRF = C (v_CRF − ω × r_CRF), ω along the CIP ≈ C's third row in the CRF.
      const Vec3 omega = 7.292115146706979e-5 * Vec3(c2t[j].row(2));
      g.v_itrf = c2t[j] * (v_crf - omega.cross(r_crf[j]));
      g.dcm_asc_crf = dcm_asc_body_ * dcm_body_from_crf(r_crf[j], v_crf);
      const frames::Spherical s = frames::spherical_from_cartesian(g.r_itrf);
      pts[j] = {g.mjd2000, s.r / 1000.0, s.theta, s.phi};
      const Vec3 sun_crf = sun_(g.t);
      const Vec3 rh = r_crf[j].normalized();
      const double along = rh.dot(sun_crf);
      g.eclipse = along < 0.0 && (r_crf[j] - along * r_crf[j].norm() * sun_crf).norm() < kEarthRadiusM;
      g.sun_cos = along;
      g.local_time = local_time_h(g.r_itrf, c2t[j] * sun_crf);
      const double lt_node = ltan_h(dt, g.t);
      const double sun_cos = g.eclipse ? -1.0 : along;
      const auto& T = sc_.temperature;
      g.t_sensor = temperature(T.sensor_mean_degC, T.sensor_orbital_amplitude_degC, T.sensor_seasonal_amplitude_degC,
                               lt_node, sun_cos);
      g.t_electronics = temperature(T.electronics_mean_degC, T.electronics_orbital_amplitude_degC,
                                    T.electronics_seasonal_amplitude_degC, lt_node, sun_cos);
    }
    std::vector<geomag::FieldRtp> bint(n + 2);
    field_.evaluate(pts, bint, eval_);
    (void)rng;
    for (int j = 0; j < n + 2; ++j) {
      GridSample& g = grid[j];
      const frames::Spherical s{pts[j].r_km, pts[j].theta, pts[j].phi};
      const Mat3 nec = frames::dcm_nec_from_itrf(s);
      const double mlat = frames::dipole_latitude(g.r_itrf, dipole_);
      const Vec3 b_nec = Vec3(-bint[j].theta, bint[j].phi, -bint[j].r) +
                         ionospheric_field_nec(sc_.field, g.local_time, mlat);
      const double dst = indices_.dst(g.mjd2000);
      const Vec3 b_itrf = nec.transpose() * b_nec + external_field_itrf(sc_.field, dst, g.r_itrf);
      const Vec3 b_crf = c2t[j].transpose() * b_itrf;
      g.b_asc = g.dcm_asc_crf * b_crf;
      g.f_true = b_itrf.norm();
    }
  }

  // Cubic Hermite interpolation of the true field in the ASC frame at `sec` seconds after grid[1].t.
  Vec3 field_at(const std::vector<GridSample>& g, double step, double sec) const {
    const double x = sec / step + 1.0;  // grid index (grid[0] is one step before the day)
    const int j = std::clamp(static_cast<int>(std::floor(x)), 1, static_cast<int>(g.size()) - 3);
    const double w = x - j;
    const Vec3 p0 = g[j].b_asc, p1 = g[j + 1].b_asc;
    const Vec3 m0 = 0.5 * (g[j + 1].b_asc - g[j - 1].b_asc);
    const Vec3 m1 = 0.5 * (g[j + 2].b_asc - g[j].b_asc);
    const double w2 = w * w, w3 = w2 * w;
    return (2 * w3 - 3 * w2 + 1) * p0 + (w3 - 2 * w2 + w) * m0 + (-2 * w3 + 3 * w2) * p1 + (w3 - w2) * m1;
  }

  void simulate_day(int d, const fs::path& out) {
    const double day_mjd = start_mjd_ + d;
    const double aux_rate = std::min(req_.rate_hz, 1.0);
    const double step = 1.0 / aux_rate;
    const int n_aux = static_cast<int>(std::llround(86400.0 * aux_rate));
    std::mt19937_64 rng(stream_seed(req_.seed, 0xDA7, static_cast<std::uint64_t>(d)));
    std::normal_distribution<double> gauss(0.0, 1.0);
    std::uniform_real_distribution<double> unif(0.0, 1.0);
    std::vector<GridSample> grid;
    build_grid(day_mjd, n_aux, step, grid, rng);

    // Day-constant in-flight parameters (the truth a daily calibration recovers).
    double tmean_s = 0.0, tmean_e = 0.0;
    for (int j = 1; j <= n_aux; ++j) {
      tmean_s += grid[j].t_sensor;
      tmean_e += grid[j].t_electronics;
    }
    tmean_s /= n_aux;
    tmean_e /= n_aux;
    const auto& F = sc_.fgm;
    // S and the intrinsic b after `days` days since the start (with the day's temperature coupling).
    auto instrument_at = [&](double days, Eigen::Vector3d& S_at, Eigen::Vector3d& b_at) {
      for (int i = 0; i < 3; ++i) {
        S_at[i] = F.sensitivity[i] * (1.0 + F.sensitivity_drift_per_day[i] * days) +
                  F.sensitivity_per_degC_daily_mean[i] * (tmean_s - sc_.temperature.sensor_mean_degC);
        b_at[i] = F.offset_nT[i] + F.offset_drift_nT_per_day[i] * days;
      }
    };
    const Vec3 sc_field(F.spacecraft_field_nT[0], F.spacecraft_field_nT[1], F.spacecraft_field_nT[2]);
    // With a smooth drift the day's truth is the instrument at 12:00 (the samples get their own).
    Eigen::Vector3d S, b;
    instrument_at(static_cast<double>(d) + (F.smooth_drift ? 0.5 : 0.0), S, b);
    const Mat3 SP = S.asDiagonal() * p_;
    const Vec3 b_eff = b + SP * sc_field;
    Eigen::Matrix<double, 3, 5> C;
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 5; ++k) C(i, k) = F.hk_coupling_nT[i][k];

    // HK on the aux grid (AR(1) magnetorquers, eclipse-driven currents).
    std::vector<telemetry::HkPayload> hk(n_aux);
    const double mtq_phi = std::exp(-step / 300.0);
    for (int j = 0; j < n_aux; ++j) {
      const GridSample& g = grid[j + 1];
      telemetry::HkPayload& h = hk[j];
      // Zenith-facing array: output follows the Sun's elevation over the array, none in eclipse.
      const double illum = g.eclipse ? 0.0 : 0.35 + 0.65 * std::max(0.0, g.sun_cos);
      h.solar_array_current_A = static_cast<float>(sc_.hk.solar_array_current_A * illum + 0.05 * gauss(rng));
      h.battery_current_A = static_cast<float>((g.eclipse ? sc_.hk.battery_discharge_A : sc_.hk.battery_charge_A) + 0.05 * gauss(rng));
      for (int k = 0; k < 3; ++k) {
        mtq_[k] = mtq_phi * mtq_[k] + std::sqrt(1.0 - mtq_phi * mtq_phi) * sc_.hk.mtq_dipole_sigma_Am2 * gauss(rng);
        h.mtq_dipole_Am2[k] = static_cast<float>(mtq_[k]);
      }
      h.status = telemetry::kStatusValid;
    }

    std::vector<Packet> packets;
    packets.reserve(static_cast<std::size_t>(n_aux) * 6 + static_cast<std::size_t>(86400.0 * req_.rate_hz));
    auto push = [&](Apid a, const time::TaiTime& t, telemetry::Payload payload) {
      Packet p;
      p.apid = a;
      p.sequence_count = seq_[telemetry::apid_index(a)];
      seq_[telemetry::apid_index(a)] = static_cast<std::uint16_t>((p.sequence_count + 1) % telemetry::kSequenceModulo);
      p.time = t.to_cuc();
      p.payload = std::move(payload);
      packets.push_back(std::move(p));
    };
    const int fgm_per_aux = std::max(1, static_cast<int>(std::llround(req_.rate_hz / aux_rate)));
    const double fgm_dt = step / fgm_per_aux;
    const auto& I = sc_.instruments;
    for (int j = 0; j < n_aux; ++j) {
      const GridSample& g = grid[j + 1];
      for (int k = 0; k < fgm_per_aux; ++k) {
        const time::TaiTime tf = time::TaiTime::from_cuc(g.t.plus_seconds(k * fgm_dt).to_cuc());
        const double sec = tf.seconds_after(grid[1].t);
        const Vec3 b_asc = field_at(grid, step, sec + F.time_shift_s);
        const Vec3 b_fgm = dcm_fgm_asc_ * b_asc;
        Eigen::Matrix<double, 5, 1> hv;
        hv << hk[j].solar_array_current_A, hk[j].battery_current_A, hk[j].mtq_dipole_Am2[0], hk[j].mtq_dipole_Am2[1],
            hk[j].mtq_dipole_Am2[2];
        Vec3 f;
        if (F.smooth_drift) {
          // The drifts at this sample's time (days since the start, with the day's fraction).
          Eigen::Vector3d St, bt;
          instrument_at(static_cast<double>(d) + sec / 86400.0, St, bt);
          const Mat3 SPt = St.asDiagonal() * p_;
          f = SPt * (b_fgm + sc_field) + bt;
        } else {
          f = SP * b_fgm + b_eff;
        }
        f += C * hv + F.noise_nT * Vec3(gauss(rng), gauss(rng), gauss(rng));
        const double wgt = std::clamp(sec / step - j, 0.0, 1.0);
        const float ts = static_cast<float>(g.t_sensor + wgt * (grid[j + 2].t_sensor - g.t_sensor));
        const float te = static_cast<float>(g.t_electronics + wgt * (grid[j + 2].t_electronics - g.t_electronics));
        const auto raw = truth_pre_.unapply({f.x(), f.y(), f.z()}, ts, te);
        push(Apid::fgm, tf, telemetry::FgmPayload{raw, ts, te, telemetry::kStatusValid});
      }
      push(Apid::cdsm, g.t, telemetry::CdsmPayload{g.f_true + I.cdsm_noise_nT * gauss(rng), telemetry::kStatusValid});
      // Star tracker: the true attitude with a small random error; either sign of q.
      const Vec3 err = sc_.attitude.asc_noise_arcsec * kArcsec * Vec3(gauss(rng), gauss(rng), gauss(rng));
      rotation::Quaternion q = rotation::quaternion_from_dcm(small_rotation(err) * g.dcm_asc_crf);
      if (unif(rng) < 0.5) q = q.negated();
      push(Apid::asc, g.t, telemetry::AscPayload{{q.q0, q.q1, q.q2, q.q3}, telemetry::kStatusValid});
      const Vec3 rn = g.r_itrf + I.gps_noise_m * Vec3(gauss(rng), gauss(rng), gauss(rng));
      push(Apid::gps, g.t,
           telemetry::GpsPayload{{rn.x(), rn.y(), rn.z()}, {g.v_itrf.x(), g.v_itrf.y(), g.v_itrf.z()}, telemetry::kStatusValid});
      const Vec3 bv = dcm_vfm_asc_ * g.b_asc + I.vfm_noise_nT * Vec3(gauss(rng), gauss(rng), gauss(rng));
      push(Apid::vfm, g.t, telemetry::VfmPayload{{bv.x(), bv.y(), bv.z()}, telemetry::kStatusValid});
      push(Apid::hk, g.t, hk[j]);
    }

    // Truth of the day.
    json day;
    day["date"] = date_string(day_mjd, false);
    day["offsets_nT"] = {b_eff.x(), b_eff.y(), b_eff.z()};
    day["offsets_intrinsic_nT"] = {b.x(), b.y(), b.z()};
    day["sensitivities"] = {S.x(), S.y(), S.z()};
    day["nonorthogonality_deg"] = sc_.fgm.nonorthogonality_deg;
    day["mean_temperature_sensor_degC"] = tmean_s;
    day["mean_temperature_electronics_degC"] = tmean_e;
    day["ascending_node_local_time_h"] = ltan_h(seconds_since_start(grid[n_aux / 2].t), grid[n_aux / 2].t);
    per_day_.push_back(day);

    const std::vector<std::uint8_t> bytes = apply_faults(packets, rng);
    const fs::path file = out / "telemetry" / ("MSS1A_TM_" + date_string(day_mjd, true) + ".bin");
    std::ofstream f(file, std::ios::binary);
    if (!f) throw std::runtime_error(file.string() + ": cannot write");
    f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    summary_.packets += packets.size();
    summary_.bytes += bytes.size();
    summary_.days = d + 1;
  }

  std::vector<std::uint8_t> apply_faults(std::vector<Packet>& packets, std::mt19937_64& rng) {
    const auto& Fp = sc_.faults;
    const std::size_t n = packets.size();
    std::vector<char> reserved(n, 0);
    std::vector<char> drop(n, 0), dup(n, 0), corrupt(n, 0);
    std::vector<std::size_t> swap_with(n, SIZE_MAX);
    std::uniform_int_distribution<std::size_t> pick(200, n > 400 ? n - 200 : 200);
    auto poisson = [&](double mean) { return mean > 0.0 ? std::poisson_distribution<int>(mean)(rng) : 0; };
    // Reserves [lo, hi] plus a margin; false when any of it is taken.
    auto reserve = [&](std::size_t lo, std::size_t hi) {
      const std::size_t a = lo > 30 ? lo - 30 : 0, b = std::min(n - 1, hi + 30);
      for (std::size_t i = a; i <= b; ++i)
        if (reserved[i]) return false;
      for (std::size_t i = a; i <= b; ++i) reserved[i] = 1;
      return true;
    };
    auto record = [&](const char* type, const Packet& p, int count = 1, double len = 0.0) {
      Fault f{type, p.apid, time::TaiTime::from_cuc(p.time).iso_utc(3), count, len};
      faults_.push_back(f);
      ++summary_.faults;
    };
    if (n < 1000) return encode_all(packets, drop, dup, corrupt, rng);
    // Gaps: all packets of one APID over a random span.
    std::uniform_real_distribution<double> glen(Fp.gap_min_s, Fp.gap_max_s);
    std::uniform_int_distribution<int> apid_pick(0, 5);
    for (int k = poisson(Fp.gaps_per_day), tries = 0; k > 0 && tries < 1000; ++tries) {
      const std::size_t i = pick(rng);
      const Apid a = telemetry::kAllApids[apid_pick(rng)];
      const double len = glen(rng);
      const double t0 = time::TaiTime::from_cuc(packets[i].time).seconds_since_1958();
      std::size_t j = i;
      while (j + 1 < n - 200 && time::TaiTime::from_cuc(packets[j + 1].time).seconds_since_1958() < t0 + len) ++j;
      if (!reserve(i, j)) continue;
      int count = 0;
      for (std::size_t m = i; m <= j; ++m) {
        if (packets[m].apid == a) {
          drop[m] = 1;
          ++count;
        }
      }
      if (count == 0) continue;
      std::size_t first = i;
      while (packets[first].apid != a) ++first;
      record("gap", packets[first], count, len);
      --k;
    }
    auto single = [&](double rate, auto&& apply) {
      for (int k = poisson(rate), tries = 0; k > 0 && tries < 1000; ++tries) {
        const std::size_t i = pick(rng);
        if (!reserve(i, i)) continue;
        apply(i);
        --k;
      }
    };
    single(Fp.corrupt_per_day, [&](std::size_t i) {
      corrupt[i] = 1;
      record("corrupt", packets[i]);
    });
    single(Fp.duplicate_per_day, [&](std::size_t i) {
      dup[i] = 1;
      record("duplicate", packets[i]);
    });
    // Re-ordering: exchange a packet with the next one of the same APID (one sample later).
    for (int k = poisson(Fp.reorder_per_day), tries = 0; k > 0 && tries < 1000; ++tries) {
      const std::size_t i = pick(rng);
      std::size_t j = i + 1;
      while (j < n - 200 && packets[j].apid != packets[i].apid) ++j;
      if (j >= n - 200 || !reserve(i, j)) continue;
      std::swap(packets[i], packets[j]);
      record("reorder", packets[j]);
      --k;
    }
    single(Fp.nan_per_day, [&](std::size_t i) {
      std::visit(
          [](auto& v) {
            using T = std::decay_t<decltype(v)>;
            const double nan = std::numeric_limits<double>::quiet_NaN();
            if constexpr (std::is_same_v<T, telemetry::FgmPayload>) v.f_raw_nT[1] = nan;
            else if constexpr (std::is_same_v<T, telemetry::CdsmPayload>) v.f_nT = nan;
            else if constexpr (std::is_same_v<T, telemetry::AscPayload>) v.q_crf_to_asc[2] = nan;
            else if constexpr (std::is_same_v<T, telemetry::GpsPayload>) v.r_itrf_m[0] = nan;
            else if constexpr (std::is_same_v<T, telemetry::VfmPayload>) v.b_vfm_nT[0] = nan;
            else v.battery_current_A = std::numeric_limits<float>::quiet_NaN();
          },
          packets[i].payload);
      record("nan", packets[i]);
    });
    return encode_all(packets, drop, dup, corrupt, rng);
  }

  std::vector<std::uint8_t> encode_all(const std::vector<Packet>& packets, const std::vector<char>& drop,
                                       const std::vector<char>& dup, const std::vector<char>& corrupt,
                                       std::mt19937_64& rng) {
    std::vector<std::uint8_t> bytes;
    bytes.reserve(packets.size() * 50);
    std::uniform_int_distribution<int> byte_value(1, 255);
    for (std::size_t i = 0; i < packets.size(); ++i) {
      if (drop[i]) continue;
      const std::size_t at = bytes.size();
      telemetry::encode(packets[i], bytes);
      const std::size_t len = bytes.size() - at;
      if (corrupt[i]) {
        std::uniform_int_distribution<std::size_t> where(0, len - 1);
        bytes[at + where(rng)] ^= static_cast<std::uint8_t>(byte_value(rng));  // CRC-16 catches any single-octet error
      }
      if (dup[i]) telemetry::encode(packets[i], bytes);
    }
    return bytes;
  }

  void simulate_swarm_day(int d, const fs::path& out) {
    const auto& sw = sc_.swarm;
    const double day_mjd = start_mjd_ + d;
    const int n = static_cast<int>(std::floor(86400.0 / sw.interval_s));
    std::mt19937_64 rng(stream_seed(req_.seed, 0x5A7A, static_cast<std::uint64_t>(d)));
    std::normal_distribution<double> gauss(0.0, sw.noise_nT);
    const time::TaiTime t0 = time::TaiTime::from_mjd2000_utc(day_mjd);
    std::vector<geomag::FieldPoint> pts(n);
    std::vector<Vec3> r_itrf(n), sun_itrf(n);
    std::vector<double> mjd(n);
    for (int k = 0; k < n; ++k) {
      const time::TaiTime t = t0.plus_seconds(k * sw.interval_s);
      Vec3 r, v;
      swarm_orbit_->state(seconds_since_start(t), r, v);
      const Mat3 m = swarm_c2t_(t);
      r_itrf[k] = m * r;
      sun_itrf[k] = m * swarm_sun_(t);
      const frames::Spherical s = frames::spherical_from_cartesian(r_itrf[k]);
      mjd[k] = t.mjd2000_utc();
      pts[k] = {mjd[k], s.r / 1000.0, s.theta, s.phi};
    }
    std::vector<geomag::FieldRtp> b(n);
    field_.evaluate(pts, b, eval_);
    std::vector<auxdata::SwarmRecord> recs(n);
    for (int k = 0; k < n; ++k) {
      const frames::Spherical s{pts[k].r_km, pts[k].theta, pts[k].phi};
      const double mlat = frames::dipole_latitude(r_itrf[k], dipole_);
      Vec3 nec = Vec3(-b[k].theta, b[k].phi, -b[k].r) +
                 ionospheric_field_nec(sc_.field, local_time_h(r_itrf[k], sun_itrf[k]), mlat) +
                 frames::dcm_nec_from_itrf(s) * external_field_itrf(sc_.field, indices_.dst(mjd[k]), r_itrf[k]);
      const double f = nec.norm() + gauss(rng);
      nec += Vec3(gauss(rng), gauss(rng), gauss(rng));
      recs[k] = {sw.spacecraft, mjd[k], 90.0 - s.theta / kDegToRad, s.phi / kDegToRad, s.r * 1000.0, f,
                 {nec.x(), nec.y(), nec.z()}};
    }
    auxdata::write_vires_csv((out / "swarm" / ("SW_SIM_" + sw.spacecraft + "_" + date_string(day_mjd, true) + ".csv")).string(),
                             recs);
    summary_.swarm_records += static_cast<std::uint64_t>(n);
  }

  void write_indices(const fs::path& dir) {
    const double first = start_mjd_ - 1.0;
    const int days = req_.days + 2;
    indices_.write_kp_gfz_3hourly((dir / "Kp_ap_since_1932.txt").string(), first, days);
    std::set<std::pair<int, int>> months;
    std::set<int> years;
    for (int d = 0; d < days; ++d) {
      const time::UtcCalendar c = time::calendar_from_mjd2000(first + d);
      months.insert({c.year, c.month});
      years.insert(c.year);
    }
    for (const auto& [y, m] : months) {
      char name[32];
      std::snprintf(name, sizeof name, "dst%02d%02d.txt", y % 100, m);
      indices_.write_dst_wdc((dir / name).string(), y, m);
    }
    for (int y : years) {
      const double y0 = std::max(first, time::mjd2000_from_date(y, 1, 1));
      const double y1 = std::min(first + days, time::mjd2000_from_date(y + 1, 1, 1));
      indices_.write_omni2((dir / ("omni2_" + std::to_string(y) + ".dat")).string(), y0,
                           static_cast<int>(std::llround((y1 - y0) * 24.0)));
    }
  }

  void write_truth(const fs::path& path) {
    json t;
    t["format"] = "fgmcal-simulation-truth/1";
    t["start"] = date_string(start_mjd_, false);
    t["days"] = req_.days;
    t["seed"] = req_.seed;
    t["rate_hz"] = req_.rate_hz;
    t["euler_deg"] = sc_.fgm.euler_deg;
    t["vfm_euler_deg"] = sc_.instruments.vfm_euler_deg;
    t["asc_mounting_euler_deg"] = sc_.attitude.asc_mounting_euler_deg;
    t["per_day"] = per_day_;
    t["time_shift_s"] = sc_.fgm.time_shift_s;
    t["hk_coupling_nT"] = sc_.fgm.hk_coupling_nT;
    t["hk_coupling_columns"] = {"solar_array_current_A", "battery_current_A", "mtq_dipole_x_Am2", "mtq_dipole_y_Am2",
                                "mtq_dipole_z_Am2"};
    t["spacecraft_field_nT"] = sc_.fgm.spacecraft_field_nT;
    t["sensitivity_drift_per_day"] = sc_.fgm.sensitivity_drift_per_day;
    t["sensitivity_per_degC_daily_mean"] = sc_.fgm.sensitivity_per_degC_daily_mean;
    t["preflight_truth"] = truth_pre_.to_json();
    t["preflight_file"] = file_pre_.to_json();
    t["external_field"] = {{"q1_nT", sc_.field.external_q1_nT},
                           {"dst_coefficients", sc_.field.external_dst_coeffs},
                           {"q1_induction", sc_.field.q1_induction},
                           {"convention", "V = a[(r/a)(q10 P10 + (q11 cos φ + s11 sin φ) P11)] + a Dst[(r/a) + Q1 (a/r)²](q̃10 P10 + (q̃11 cos φ + s̃11 sin φ) P11), geographic"}};
    t["ionosphere"] = {{"sq_amplitude_nT", sc_.field.sq_amplitude_nT}, {"eej_amplitude_nT", sc_.field.eej_amplitude_nT}};
    t["models"] = {{"core", sc_.field.core_model}, {"static", sc_.field.static_model}, {"static_nmax", sc_.field.static_nmax},
                   {"core_epoch", sc_.field.core_epoch}};
    t["noise"] = {{"fgm_nT", sc_.fgm.noise_nT},
                  {"cdsm_nT", sc_.instruments.cdsm_noise_nT},
                  {"vfm_nT", sc_.instruments.vfm_noise_nT},
                  {"asc_arcsec", sc_.attitude.asc_noise_arcsec},
                  {"gps_m", sc_.instruments.gps_noise_m},
                  {"swarm_nT", sc_.swarm.noise_nT}};
    const double node_rate_deg_day = orbit_->node_rate() / kDegToRad * 86400.0;
    const double sun_rate_deg_day = 360.0 / 365.2422;
    t["orbit"] = {{"inclination_deg", sc_.orbit.inclination_deg},
                  {"altitude_km", sc_.orbit.altitude_km},
                  {"period_s", orbit_->period_s()},
                  {"node_rate_deg_per_day", node_rate_deg_day},
                  {"local_time_drift_h_per_day", (node_rate_deg_day - sun_rate_deg_day) / 15.0},
                  {"local_time_precession_period_days", 360.0 / std::abs(node_rate_deg_day - sun_rate_deg_day)}};
    json faults = json::array();
    std::map<std::string, std::map<std::string, int>> counts;
    for (const auto& f : faults_) {
      faults.push_back({{"type", f.type}, {"apid", telemetry::apid_name(f.apid)}, {"utc", f.utc}, {"packets", f.packets},
                        {"length_s", f.length_s}});
      counts[f.type][std::string(telemetry::apid_name(f.apid))] += 1;
    }
    t["faults"] = faults;
    t["fault_counts"] = counts;
    t["scenario"] = sc_.to_json();
    std::ofstream(path) << t.dump(1) << "\n";
  }

  SimulationRequest req_;
  Scenario sc_;
  double start_mjd_ = 0.0;
  time::TaiTime start_;
  geomag::FieldModel field_;
  geomag::EvalOptions eval_;
  Vec3 dipole_;
  std::unique_ptr<CircularOrbit> orbit_, swarm_orbit_;
  auxdata::GeomagneticIndices indices_;
  Mat3 dcm_asc_body_, dcm_fgm_asc_, dcm_vfm_asc_, p_;
  auxdata::Preflight truth_pre_, file_pre_;
  frames::CrfToItrf c2t_, swarm_c2t_;
  frames::SunDirection sun_, swarm_sun_;
  std::array<std::uint16_t, 6> seq_{};
  std::array<double, 3> mtq_{};
  std::vector<json> per_day_;
  std::vector<Fault> faults_;
  SimulationSummary summary_;
};

}  // namespace

SimulationSummary simulate(const SimulationRequest& request, const std::function<void(int, int)>& progress) {
  Mission m(request);
  return m.run(progress);
}

}  // namespace fgmcal::sim
