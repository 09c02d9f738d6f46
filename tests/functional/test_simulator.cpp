// The mission simulator: outputs, exact fault bookkeeping, physics checks
// against independent constructions, determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <Eigen/LU>
#include <nlohmann/json.hpp>

#include "fgmcal/auxdata/preflight.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/sim/environment.hpp"
#include "fgmcal/sim/simulator.hpp"
#include "fgmcal/telemetry/reader.hpp"
#include "../support/sim.hpp"

using namespace fgmcal;
namespace fs = std::filesystem;
using nlohmann::json;
using fgmcal::test::read_json;
using fgmcal::test::run_sim;

namespace {

constexpr double kPi = fgmcal::frames::kPi;


std::vector<telemetry::Packet> read_all(const fs::path& dir, telemetry::ReaderStats* stats = nullptr) {
  std::vector<telemetry::Packet> out;
  telemetry::PacketReader r({}, [&](const telemetry::Packet& p) { out.push_back(p); });
  telemetry::read_paths({(dir / "telemetry").string()}, r);
  if (stats) *stats = r.stats();
  return out;
}

// R(q) of ICD §2, typed in independently of the library.
frames::Mat3 icd_r(const std::array<double, 4>& q) {
  const double q0 = q[0], q1 = q[1], q2 = q[2], q3 = q[3];
  frames::Mat3 m;
  m << 1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 + q0 * q3), 2 * (q1 * q3 - q0 * q2), 2 * (q1 * q2 - q0 * q3),
      1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 + q0 * q1), 2 * (q1 * q3 + q0 * q2), 2 * (q2 * q3 - q0 * q1),
      1 - 2 * (q1 * q1 + q2 * q2);
  return m;
}
frames::Mat3 icd_euler(const std::array<double, 3>& deg) {
  auto r3 = [](double x) {
    frames::Mat3 m;
    m << std::cos(x), std::sin(x), 0, -std::sin(x), std::cos(x), 0, 0, 0, 1;
    return m;
  };
  auto r2 = [](double x) {
    frames::Mat3 m;
    m << std::cos(x), 0, -std::sin(x), 0, 1, 0, std::sin(x), 0, std::cos(x);
    return m;
  };
  const double d = kPi / 180.0;
  return r3(deg[2] * d) * r2(deg[1] * d) * r3(deg[0] * d);
}

}  // namespace

TEST(Simulator, FaultsAreReportedExactlyByTheReader) {
  const fs::path dir = run_sim("faults", 2, 0.2, 5);
  const json truth = read_json(dir / "truth.json");
  telemetry::ReaderStats s;
  read_all(dir, &s);
  std::map<std::string, std::map<std::string, int>> c = truth.at("fault_counts").get<decltype(c)>();
  auto count = [&](const std::string& type, const std::string& apid) {
    return c.count(type) && c[type].count(apid) ? c[type][apid] : 0;
  };
  int corrupt = 0, nan = 0;
  for (telemetry::Apid a : telemetry::kAllApids) {
    const std::string n(telemetry::apid_name(a));
    // Each corrupt packet is one CRC reject and one break in its APID's sequence.
    EXPECT_EQ(s.of(a).gaps, static_cast<std::uint64_t>(count("gap", n) + count("corrupt", n))) << n;
    EXPECT_EQ(s.of(a).duplicates, static_cast<std::uint64_t>(count("duplicate", n))) << n;
    EXPECT_EQ(s.of(a).late, 0u) << n;
    corrupt += count("corrupt", n);
    nan += count("nan", n);
  }
  EXPECT_GT(truth.at("faults").size(), 10u);
  EXPECT_EQ(s.rejected.crc, static_cast<std::uint64_t>(corrupt));
  EXPECT_EQ(s.rejected.non_finite, static_cast<std::uint64_t>(nan));
  EXPECT_EQ(s.rejected.length + s.rejected.version + s.rejected.apid + s.rejected.truncated, 0u);
}

TEST(Simulator, DeterministicForASeed) {
  const fs::path a = run_sim("seed-a", 1, 0.1, 11), b = run_sim("seed-b", 1, 0.1, 11), c = run_sim("seed-c", 1, 0.1, 12);
  auto bytes = [](const fs::path& d) {
    std::ifstream in(d / "telemetry" / "MSS1A_TM_20231120.bin", std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  EXPECT_EQ(bytes(a), bytes(b));
  EXPECT_NE(bytes(a), bytes(c));
  EXPECT_EQ(read_json(a / "truth.json"), read_json(b / "truth.json"));
}

TEST(Simulator, PhysicsChecks) {
  // No faults, so that every sample pairs up.
  const json no_faults = {{"faults", fgmcal::test::no_faults()}};
  const fs::path dir = run_sim("physics", 4, 0.1, 3, no_faults);
  const json truth = read_json(dir / "truth.json");
  const auto pre = auxdata::Preflight::read((dir / "preflight.json").string());
  const auto packets = read_all(dir);
  std::map<std::uint32_t, telemetry::FgmPayload> fgm;
  std::map<std::uint32_t, double> cdsm;
  std::map<std::uint32_t, telemetry::GpsPayload> gps;
  std::map<std::uint32_t, std::array<double, 4>> asc;
  for (const auto& p : packets) {
    if (p.time.fine != 0) continue;
    if (auto* f = std::get_if<telemetry::FgmPayload>(&p.payload)) fgm[p.time.coarse] = *f;
    if (auto* f = std::get_if<telemetry::CdsmPayload>(&p.payload)) cdsm[p.time.coarse] = f->f_nT;
    if (auto* f = std::get_if<telemetry::GpsPayload>(&p.payload)) gps[p.time.coarse] = *f;
    if (auto* f = std::get_if<telemetry::AscPayload>(&p.payload)) asc[p.time.coarse] = f->q_crf_to_asc;
  }
  ASSERT_EQ(fgm.size(), 4u * 8640u);

  // 1. ITRF positions at the orbit's radius (circular: a = R_eq + 450 km), GPS noise 0.5 m.
  double worst_r = 0.0;
  for (const auto& [t, g] : gps) {
    const double r = std::hypot(g.r_itrf_m[0], g.r_itrf_m[1], g.r_itrf_m[2]);
    worst_r = std::max(worst_r, std::abs(r - (6378137.0 + 450e3)));
  }
  EXPECT_LT(worst_r, 5.0);  // 0.5 m noise per axis: 10σ

  // 2. |B| from the FGM, corrected with the pre-flight file and the day's true
  //    parameters (B = P⁻¹ S⁻¹ (F − b)), equals the CDSM within the noise:
  //    FGM 0.1 nT per axis and CDSM 0.05 nT → σ ≈ 0.112 nT.
  const auto& day0 = truth.at("per_day")[0];
  const auto S = day0.at("sensitivities").get<std::array<double, 3>>();
  const auto b = day0.at("offsets_nT").get<std::array<double, 3>>();
  const auto u = day0.at("nonorthogonality_deg").get<std::array<double, 3>>();
  const double d = kPi / 180.0;
  frames::Mat3 P;
  const double s2 = std::sin(u[1] * d), s3 = std::sin(u[2] * d);
  P << 1, 0, 0, -std::sin(u[0] * d), std::cos(u[0] * d), 0, s2, s3, std::sqrt(1 - s2 * s2 - s3 * s3);
  double sum = 0.0, sum2 = 0.0;
  int n = 0;
  const std::uint32_t day1 = fgm.begin()->first + 86400;
  for (const auto& [t, f] : fgm) {
    if (t >= day1) break;
    const auto F = pre.apply(f.f_raw_nT, f.t_sensor_degC, f.t_electronics_degC);
    const frames::Vec3 B = P.inverse() * frames::Vec3((F[0] - b[0]) / S[0], (F[1] - b[1]) / S[1], (F[2] - b[2]) / S[2]);
    const double diff = B.norm() - cdsm.at(t);
    sum += diff;
    sum2 += diff * diff;
    ++n;
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_LT(std::abs(mean), 0.01);  // 8640 samples: 5σ of the mean is 0.006 nT
  EXPECT_GT(sd, 0.09);
  EXPECT_LT(sd, 0.135);

  // 3. Quaternions against an independent construction: the nadir direction
  //    (−r̂ from GPS, rotated to the CRF) seen in the ASC frame must be the
  //    body z axis through the ASC mounting, R_mount·ẑ, to the star-tracker
  //    noise (3″ per axis) — 20″ is > 5σ. Both signs of q must occur.
  const auto mount = icd_euler(truth.at("asc_mounting_euler_deg").get<std::array<double, 3>>());
  const frames::Vec3 expected = mount * frames::Vec3::UnitZ();
  int negative = 0, checked = 0;
  double worst_angle = 0.0;
  for (auto it = asc.begin(); it != asc.end(); std::advance(it, 7)) {
    const auto [t, q] = *it;
    const auto& g = gps.at(t);
    const frames::Mat3 c2t = frames::dcm_itrf_from_crf(time::TaiTime::from_seconds(t));
    const frames::Vec3 r_crf = c2t.transpose() * frames::Vec3(g.r_itrf_m[0], g.r_itrf_m[1], g.r_itrf_m[2]);
    const frames::Vec3 seen = icd_r(q) * (-r_crf.normalized());
    worst_angle = std::max(worst_angle, std::acos(std::min(1.0, seen.dot(expected))) / d * 3600.0);
    negative += q[0] < 0.0;
    ++checked;
    if (std::distance(it, asc.end()) <= 7) break;
  }
  std::printf("|B| FGM − CDSM: mean %.4f nT, sd %.4f nT; worst nadir angle %.2f\"; q0 < 0 in %d of %d\n", mean, sd,
              worst_angle, negative, checked);
  EXPECT_LT(worst_angle, 20.0);
  EXPECT_GT(negative, checked / 4);
  EXPECT_LT(negative, 3 * checked / 4);

  // 4. The local time of the ascending node drifts as J2 and the Sun's motion say:
  //    Ω̇ − ṡ = −5.92 − 0.986 °/day ≈ −0.461 h/day, i.e. a 52-day cycle. Measure it
  //    at the northward equator crossings (z from − to +) from GPS and the Sun.
  std::vector<std::pair<double, double>> nodes;  // (day, LT h)
  frames::SunDirection sun;
  const telemetry::GpsPayload* prev = nullptr;
  std::uint32_t prev_t = 0;
  for (const auto& [t, g] : gps) {
    if (prev && prev->r_itrf_m[2] < 0.0 && g.r_itrf_m[2] >= 0.0) {
      const double w = -prev->r_itrf_m[2] / (g.r_itrf_m[2] - prev->r_itrf_m[2]);
      const time::TaiTime tn = time::TaiTime::from_seconds(prev_t, w * (t - prev_t));
      const frames::Vec3 s = frames::dcm_itrf_from_crf(tn) * sun(tn);
      frames::Vec3 r(prev->r_itrf_m[0] + w * (g.r_itrf_m[0] - prev->r_itrf_m[0]),
                     prev->r_itrf_m[1] + w * (g.r_itrf_m[1] - prev->r_itrf_m[1]), 0.0);
      nodes.emplace_back(tn.mjd2000_utc(), sim::local_time_h(r, s));
    }
    prev = &g;
    prev_t = t;
  }
  ASSERT_GT(nodes.size(), 50u);
  // Least-squares slope of the unwrapped local time.
  double sx = 0, sy = 0, sxx = 0, sxy = 0, last = nodes[0].second, off = 0;
  for (auto& [x, y] : nodes) {
    if (y - last > 12) off -= 24;
    if (y - last < -12) off += 24;
    last = y;
    const double yy = y + off;
    sx += x;
    sy += yy;
    sxx += x * x;
    sxy += x * yy;
  }
  const double m = static_cast<double>(nodes.size());
  const double slope = (m * sxy - sx * sy) / (m * sxx - sx * sx);
  std::printf("node local-time drift %.4f h/day from %zu crossings\n", slope, nodes.size());
  // The equation of time changes by < 0.01 h/day in November: 3 % covers it.
  EXPECT_NEAR(slope, truth.at("orbit").at("local_time_drift_h_per_day").get<double>(), 0.015);
  EXPECT_NEAR(slope, -0.461, 0.015);
  EXPECT_NEAR(truth.at("orbit").at("local_time_precession_period_days").get<double>(), 52.0, 1.0);
}

TEST(Simulator, ScenarioKeysAreChecked) {
  EXPECT_THROW(sim::Scenario::from_json({{"fgm", {{"offsets", {1, 2, 3}}}}}), sim::ScenarioError);
  EXPECT_THROW(sim::Scenario::from_json({{"orbits", json::object()}}), sim::ScenarioError);
  try {
    sim::Scenario::from_json({{"fgm", {{"offsets", {1, 2, 3}}}}});
  } catch (const sim::ScenarioError& e) {
    EXPECT_NE(std::string(e.what()).find("fgm.offsets"), std::string::npos);
  }
  const auto s = sim::Scenario::from_json({{"fgm", {{"time_shift_s", 0.035}}}});
  EXPECT_DOUBLE_EQ(s.fgm.time_shift_s, 0.035);
  EXPECT_DOUBLE_EQ(s.fgm.offset_nT[0], -39.53);  // the rest keeps the paper's defaults
  EXPECT_EQ(sim::Scenario::from_json(s.to_json()).to_json(), s.to_json());
}
