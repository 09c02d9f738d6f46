// The daily product (ICD §7) on a simulated day: every flag bit against the
// simulator's truth and the gaps and faults put in, and every variable and
// attribute of the CDF as the users' reader (jcdf) lists it.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <chrono>
#include <fstream>
#include <set>

#include "fgmcal/calib/daily.hpp"
#include "fgmcal/cdf/writer.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/rotation.hpp"
#include "fgmcal/core/sha256.hpp"
#include "fgmcal/euler/day_geometry.hpp"
#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/products/day.hpp"
#include "fgmcal/products/files.hpp"
#include "../support/jcdf.hpp"
#include "../support/csv.hpp"
#include "../support/sim.hpp"

namespace fs = std::filesystem;
using namespace fgmcal;
using nlohmann::json;

namespace {

constexpr double kAscOutFrom = 20000, kAscOutTo = 20120;        // ASC removed: a 121 s gap
constexpr double kAscThinFrom = 30000, kAscThinTo = 30600;      // every ASC sample but one in five: 5 s gaps
constexpr double kCdsmOutFrom = 40000, kCdsmOutTo = 40060;      // CDSM removed
constexpr double kGpsOutFrom = 60000, kGpsOutTo = 60600;        // GPS removed: a 601 s gap
const std::set<long> kSpikes{5000, 50001, 70000};                // FGM samples scaled by 1.001 (~40 nT in |B|)

struct Day {
  dataset::Dataset data;
  auxdata::Preflight pre;
  auxdata::GeomagneticIndices idx;
  json truth;
  std::vector<dataset::GpsSample> gps_truth;  // every GPS sample, before the stretch was removed
  calib::DayResult fit;
  double t0 = 0;       // 00:00 UTC of the day (TAI seconds)
  double first = 0;    // first FGM tag
};

// One simulated day at 1 Hz without link faults; the stretches above taken out afterwards.
const Day& day() {
  static const Day d = [] {
    Day x;
    json sc;
    sc["swarm"] = {{"enabled", false}};
    sc["faults"] = test::no_faults();
    const fs::path dir = test::run_sim("products", 1, 1.0, 21, sc);
    x.data = dataset::load({(dir / "telemetry").string()});
    x.pre = auxdata::Preflight::read((dir / "preflight.json").string());
    x.idx.add_folder((dir / "indices").string());
    x.truth = test::read_json(dir / "truth.json");
    fs::remove_all(dir);
    x.fit = calib::calibrate_days(x.data, x.pre, {}).at(0);
    x.t0 = time::TaiTime::parse_iso_utc("2023-11-20").seconds_since_1958();
    x.first = x.data.fgm.front().t;
    auto out = [&](auto& series, double a, double b, int keep_every) {
      std::erase_if(series, [&, k = 0](const auto& s) mutable {
        if (s.t < x.first + a || s.t >= x.first + b) return false;
        return keep_every == 0 || (k++ % keep_every) != 0;
      });
    };
    out(x.data.asc, kAscOutFrom, kAscOutTo, 0);
    out(x.data.asc, kAscThinFrom, kAscThinTo, 5);
    out(x.data.cdsm, kCdsmOutFrom, kCdsmOutTo, 0);
    x.gps_truth = x.data.gps;
    out(x.data.gps, kGpsOutFrom, kGpsOutTo, 0);
    for (long i : kSpikes)
      for (double& v : x.data.fgm[static_cast<std::size_t>(i)].f_raw_nT) v *= 1.001;
    return x;
  }();
  return d;
}

const geomag::FieldModel& reference_model() {
  static const geomag::FieldModel m = [] {
    const std::string models = std::string(FGMCAL_SOURCE_DIR) + "/config/models/";
    return geomag::FieldModel::load({models + "CHAOS-7.18_core.shc", models + "CHAOS-7_static.shc"});
  }();
  return m;
}

products::DayInputs inputs(const Day& d, bool own_day, double segment_end) {
  products::DayInputs in;
  in.data = &d.data;
  in.preflight = &d.pre;
  in.indices = &d.idx;
  in.scalar.date = "2023-11-20";  // a daily fit, no curve
  in.scalar.own_day = own_day;
  in.scalar.parameters = d.fit.fit.parameters;
  in.scalar.sigma = d.fit.fit.sigma;
  const auto e = d.truth["euler_deg"].get<std::array<double, 3>>();
  in.segments.push_back({d.t0, segment_end, "2023-11-20T00:00:00Z", "2023-11-20T12:00:00Z", e, {0.1, 0.2, 0.3}});
  in.selection = euler::Selection::preset("night");
  const auto& model = reference_model();
  geomag::EvalOptions lenient;
  lenient.extrapolate = true;
  const auto g = model.coefficients(geomag::Source::internal, 8724.0, lenient);
  in.dipole_axis = frames::dipole_axis(g[0], g[1], g[2]);
  in.model = &model;
  in.model_nmax = 20;
  return in;
}

// Distance from t to the nearest sample of a series.
template <class S>
double nearest(const std::vector<S>& v, double t) {
  const std::size_t k = dataset::lower_index(v, t);
  double d = INFINITY;
  if (k < v.size()) d = v[k].t - t;
  if (k > 0) d = std::min(d, t - v[k - 1].t);
  return d;
}

}  // namespace

TEST(ProductDay, EveryFlagBitIsSetExactlyWhereTheTruthSaysSo) {
  const Day& d = day();
  const double half = d.t0 + 43200.0;
  const auto c = products::compute_day(inputs(d, true, half), d.t0, d.t0 + 86400.0);
  ASSERT_EQ(c.n, d.data.fgm.size());
  std::map<std::string, std::size_t> seen;
  for (std::size_t i = 0; i < c.n; ++i) {
    const double t = d.data.fgm[i].t, rel = t - d.first;
    // Attitude: the gap around the sample between two valid star-tracker samples.
    const std::size_t k = dataset::lower_index(d.data.asc, t - 1e-6);
    const bool at_tag = k < d.data.asc.size() && std::abs(d.data.asc[k].t - t) < 1e-6;
    const double gap = (k == 0 || k >= d.data.asc.size()) ? INFINITY : d.data.asc[k].t - d.data.asc[k - 1].t;
    const bool no_att = !at_tag && gap > 10.0;
    const bool interp = !at_tag && gap > 1.0 && gap <= 10.0;
    // The stretches put in are exactly where these apply.
    if (no_att) {
      EXPECT_TRUE(rel > kAscOutFrom - 1 && rel < kAscOutTo) << i;
    }
    if (interp) {
      EXPECT_TRUE(rel > kAscThinFrom - 1 && rel < kAscThinTo + 5) << i;
    }
    const bool no_cdsm = nearest(d.data.cdsm, t) > 1.0 + 1e-6;
    if (no_cdsm) {
      EXPECT_TRUE(rel > kCdsmOutFrom && rel < kCdsmOutTo - 1) << i;
    }
    // Position (bit 5): no GPS sample within 60 s; only in the middle of the stretch removed.
    const bool no_pos = nearest(d.data.gps, t) > 60.0 + 1e-6;
    if (no_pos) {
      EXPECT_TRUE(rel > kGpsOutFrom + 59 && rel < kGpsOutTo - 59) << i;
    }
    std::uint32_t want_b = (no_att ? 1u : 0u) | (interp ? 2u : 0u) | (t >= half ? 8u : 0u) |
                           (kSpikes.count(static_cast<long>(i)) ? 16u : 0u) | (no_pos ? 32u : 0u);
    EXPECT_EQ(c.flags_b[i], want_b) << "row " << i << " t+" << rel;
    EXPECT_EQ(c.flags_f[i], no_cdsm ? 1u : 0u) << "row " << i;
    // FILLVAL exactly where a flag says why (ICD §7.1–7.2): bit 0 B_NEC, q_NEC_CRF and Att_error;
    // bit 5 the position, B_NEC, B_NEC_Model, MLT and q_NEC_CRF (which needs the NEC frame);
    // Flags_F F, F_error, dF.
    const auto fill = [](double v) { return v == products::kFillDouble; };
    EXPECT_EQ(fill(c.b_nec[3 * i]), no_att || no_pos) << i;
    EXPECT_EQ(fill(c.att_error_mdeg[i]), no_att) << i;
    EXPECT_EQ(fill(c.q_nec_crf[4 * i]), no_att || no_pos) << i;
    for (const double v : {c.latitude_deg[i], c.longitude_deg[i], c.radius_m[i], c.mlt_h[i], c.b_nec_model[3 * i]})
      EXPECT_EQ(fill(v), no_pos) << i;
    EXPECT_TRUE(std::isfinite(c.b_nec_model[3 * i])) << i;
    EXPECT_EQ(fill(c.f_nT[i]), no_cdsm);
    EXPECT_EQ(fill(c.f_error_nT[i]), no_cdsm);
    EXPECT_EQ(fill(c.df_nT[i]), no_cdsm);
    for (int k = 0; k < 3; ++k) EXPECT_FALSE(fill(c.b_fgm[3 * i + k]) || fill(c.b_error[3 * i + k])) << i;
    // Flags_Q from the indices and the night selection (Kp < 2, |Dst| < 15 nT, |By| < 3 nT, MLT 21–03 h).
    const double m = c.mjd2000[i];
    const double kp = d.idx.kp(m), dst = d.idx.dst(m), by = d.idx.imf_by(m);
    std::uint32_t want_q = 0;
    if (!std::isfinite(kp) || !std::isfinite(dst) || !std::isfinite(by)) want_q |= 32u;
    if (std::isfinite(kp) && !(kp < 2.0)) want_q |= 1u;
    if (std::isfinite(dst) && !(std::abs(dst) < 15.0)) want_q |= 2u;
    if (std::isfinite(by) && !(std::abs(by) < 3.0)) want_q |= 8u;
    // Without a position MLT is unknown: the selection's bit 4 is then set (criterion not met).
    EXPECT_EQ(c.flags_selection[i] & ~16u, want_q) << "row " << i;
    if (no_pos) {
      EXPECT_TRUE(c.flags_selection[i] & 16u) << i;
    }
    static const char* kQ[] = {"q0", "q1", "q2", "q3", "q4", "q5"};
    static const char* kB[] = {"b0", "b1", "b2", "b3", "b4", "b5"};
    for (std::uint32_t bit = 0; bit < 6; ++bit)
      if (c.flags_selection[i] & (1u << bit)) ++seen[kQ[bit]];
    for (std::uint32_t bit = 0; bit < 6; ++bit)
      if (c.flags_b[i] & (1u << bit)) ++seen[kB[bit]];
  }
  // Each bit of Flags_B occurs, and the counts are those of the stretches.
  EXPECT_EQ(seen["b0"], 120u);  // tags 20000…20119 lie strictly inside the 121 s gap
  EXPECT_GT(seen["b1"], 400u);
  EXPECT_EQ(seen["b3"], c.n - static_cast<std::size_t>(std::count_if(d.data.fgm.begin(), d.data.fgm.end(),
                                                                        [&](const auto& f) { return f.t < half; })));
  EXPECT_EQ(seen["b4"], kSpikes.size());
  EXPECT_EQ(seen["b5"], 480u);  // tags 60060…60539: more than 60 s from both ends of the 601 s gap
  EXPECT_GT(seen["q4"], 0u);  // day side
  EXPECT_LT(seen["q4"], c.n);
  EXPECT_EQ(c.counts.at("no_cdsm"), 58u);  // tags 40001…40058: the neighbours 40000−1 and 40060 are > 1 s away
  // The day's own fit not usable: every row says so.
  const auto other = products::compute_day(inputs(d, false, d.t0 + 86400.0), d.t0, d.t0 + 86400.0);
  for (std::size_t i = 0; i < other.n; ++i) ASSERT_EQ(other.flags_b[i] & 12u, 4u) << i;
}

TEST(ProductDay, VectorsFollowTheFramesOfTheIcd) {
  const Day& d = day();
  const auto c = products::compute_day(inputs(d, true, d.t0 + 86400.0), d.t0, d.t0 + 86400.0);
  const auto e = d.truth["euler_deg"].get<std::array<double, 3>>();
  const double r = frames::kDegToRad;
  const euler::Mat3 RE = rotation::dcm_from_euler323({e[0] * r, e[1] * r, e[2] * r});
  int checked = 0;
  for (std::size_t i = 0; i < c.n; i += 1013) {
    if (c.flags_b[i] & 3u) continue;
    const double t = d.data.fgm[i].t;
    const auto& a = d.data.asc[dataset::lower_index(d.data.asc, t - 1e-6)];
    ASSERT_NEAR(a.t, t, 1e-6);
    const double q0 = a.q[0], q1 = a.q[1], q2 = a.q[2], q3 = a.q[3];
    euler::Mat3 Rq;  // ICD §2, typed in
    Rq << 1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 + q0 * q3), 2 * (q1 * q3 - q0 * q2), 2 * (q1 * q2 - q0 * q3),
        1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 + q0 * q1), 2 * (q1 * q3 + q0 * q2), 2 * (q2 * q3 - q0 * q1),
        1 - 2 * (q1 * q1 + q2 * q2);
    const auto& g = d.data.gps[dataset::lower_index(d.data.gps, t - 1e-6)];
    const euler::Vec3 pos(g.r_itrf_m[0], g.r_itrf_m[1], g.r_itrf_m[2]);
    const auto w = static_cast<std::int64_t>(t);
    const euler::Mat3 C = frames::dcm_itrf_from_crf(time::TaiTime::from_seconds(w, t - w));  // full eraC2t06a
    // NEC by hand: N = −θ̂, E = φ̂, C = −r̂.
    const double th = std::acos(pos.z() / pos.norm()), ph = std::atan2(pos.y(), pos.x());
    const euler::Vec3 rh(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
    const euler::Vec3 thh(std::cos(th) * std::cos(ph), std::cos(th) * std::sin(ph), -std::sin(th)), phh(-std::sin(ph), std::cos(ph), 0);
    euler::Mat3 nec;
    nec.row(0) = -thh;
    nec.row(1) = phh;
    nec.row(2) = -rh;
    const euler::Vec3 bf(c.b_fgm[3 * i], c.b_fgm[3 * i + 1], c.b_fgm[3 * i + 2]);
    const euler::Vec3 want = nec * C * Rq.transpose() * RE.transpose() * bf;
    // Cached C2T (< 1e-11 rad) of a 50 µT field: 1e-6 nT; 1e-5 nT leaves room for rounding.
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(c.b_nec[3 * i + k], want[k], 1e-5) << i;
    // R(q_NEC_CRF) with the ICD's formula equals NEC · C2T; the file holds (q1, q2, q3, q4), q4
    // the scalar part (Swarm's order): read as a Swarm user reads it.
    const double p1 = c.q_nec_crf[4 * i], p2 = c.q_nec_crf[4 * i + 1], p3 = c.q_nec_crf[4 * i + 2], p0 = c.q_nec_crf[4 * i + 3];
    euler::Mat3 Rp;
    Rp << 1 - 2 * (p2 * p2 + p3 * p3), 2 * (p1 * p2 + p0 * p3), 2 * (p1 * p3 - p0 * p2), 2 * (p1 * p2 - p0 * p3),
        1 - 2 * (p1 * p1 + p3 * p3), 2 * (p2 * p3 + p0 * p1), 2 * (p1 * p3 + p0 * p2), 2 * (p2 * p3 - p0 * p1),
        1 - 2 * (p1 * p1 + p2 * p2);
    EXPECT_LT((Rp - nec * C).cwiseAbs().maxCoeff(), 1e-9) << i;
    EXPECT_GE(p0, 0.0);
    EXPECT_NEAR(p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3, 1.0, 1e-12);
    // Back to CRF both ways: from B_NEC with q_NEC_CRF, and from B_FGM with the Euler angles and
    // the ASC quaternion (ICD §2). A scalar-first reading of the file would miss by ~B (nT × 10⁴).
    const euler::Vec3 bn(c.b_nec[3 * i], c.b_nec[3 * i + 1], c.b_nec[3 * i + 2]);
    const euler::Vec3 crf_from_nec = Rp.transpose() * bn, crf_from_fgm = Rq.transpose() * RE.transpose() * bf;
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(crf_from_nec[k], crf_from_fgm[k], 1e-5) << i;
    // B_NEC_Model: the model's synthesis at the GPS position and time, in NEC by hand. The rows'
    // model is exact at nodes 10 s apart and cubic between, over positions with the simulated
    // GPS noise (0.5 m, ≤ 0.04 nT/m): within 0.1 nT (test_along_track and the cache test
    // below); a wrong frame, time or position would miss by nT to µT.
    {
      geomag::EvalOptions eo;
      eo.nmax = 20;
      const geomag::FieldPoint pt{c.mjd2000[i], pos.norm() / 1000.0, th, ph};
      std::vector<std::array<double, 3>> xyz(1);
      reference_model().evaluate_along_track(std::span(&pt, 1), std::span(&t, 1), xyz, 0.0, eo);
      const euler::Vec3 bm = nec * euler::Vec3(xyz[0][0], xyz[0][1], xyz[0][2]);
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(c.b_nec_model[3 * i + k], bm[k], 0.1) << i;
    }
    // Position: geocentric latitude, longitude −180…180, radius.
    EXPECT_NEAR(c.latitude_deg[i], 90.0 - th / r, 1e-9);
    EXPECT_NEAR(c.longitude_deg[i], ph / r, 1e-9);
    EXPECT_NEAR(c.radius_m[i], pos.norm(), 1e-6);
    // F: the CDSM sample of the same tag (1 Hz, aligned); dF = F − |B_FGM|.
    const auto& f = d.data.cdsm[dataset::lower_index(d.data.cdsm, t - 1e-6)];
    if (std::abs(f.t - t) < 1e-6) {
      EXPECT_EQ(c.f_nT[i], f.f_nT);
      EXPECT_NEAR(c.df_nT[i], f.f_nT - bf.norm(), 1e-9);
      EXPECT_EQ(c.f_error_nT[i], c.cdsm_noise_nT);  // at a CDSM tag: the noise level alone
    }
    ++checked;
  }
  EXPECT_GT(checked, 60);
  // The CDSM noise level F_error starts from, estimated from the day's samples: the simulated
  // one (truth). Third differences over ~86 000 samples: the MAD's relative σ ≈ 1.6/√n ≈ 0.6 %;
  // the orbit's third difference at 1 Hz (< 10⁻⁵ nT) does not count; 5 % leaves room.
  const double cdsm_noise = d.truth["noise"]["cdsm_nT"].get<double>();
  EXPECT_NEAR(c.cdsm_noise_nT, cdsm_noise, 0.05 * cdsm_noise);
}

// Across the GPS stretch removed, samples within 60 s of a GPS sample get a position propagated
// from it (ICD §7.2 bit 5: a position wherever a GPS sample lies within 60 s).
TEST(ProductDay, PositionsInAGpsGapArePropagatedFromTheNearestSample) {
  const Day& d = day();
  const auto c = products::compute_day(inputs(d, true, d.t0 + 86400.0), d.t0, d.t0 + 86400.0);
  double worst = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < c.n; ++i) {
    const double t = d.data.fgm[i].t, rel = t - d.first;
    if (rel < kGpsOutFrom || rel >= kGpsOutTo || (c.flags_b[i] & 32u)) continue;
    // The truth: the GPS sample removed at this tag (1 Hz, aligned with the FGM).
    const auto& g = d.gps_truth[dataset::lower_index(d.gps_truth, t - 1e-6)];
    ASSERT_NEAR(g.t, t, 1e-6);
    const double r = c.radius_m[i], th = (90.0 - c.latitude_deg[i]) * frames::kDegToRad, ph = c.longitude_deg[i] * frames::kDegToRad;
    const euler::Vec3 p(r * std::sin(th) * std::cos(ph), r * std::sin(th) * std::sin(ph), r * std::cos(th));
    worst = std::max(worst, (p - euler::Vec3(g.r_itrf_m[0], g.r_itrf_m[1], g.r_itrf_m[2])).norm());
    ++n;
  }
  std::printf("%zu positions propagated into the GPS gap: largest distance to the removed samples %.2f m\n", n, worst);
  EXPECT_EQ(n, 120u);  // 60 s either side
  // The propagation has two-body and J2 gravity; the simulator's orbit is a circle at the mean
  // motion with the node precessing (not a force model), from which J2's acceleration (up to
  // 3·J2·(a_E/r)²·g ≈ 0.024 m/s² at 450 km) departs by ≤ ½·0.024·60² ≈ 43 m over 60 s, with the
  // GPS noise (0.5 m; its velocity's over 60 s) on top. A Hermite cubic across the 601 s gap
  // would miss by kilometres, a wrong frame or sign by more.
  EXPECT_LT(worst, 50.0);
}

namespace {

bool same_columns(const products::DayColumns& a, const products::DayColumns& b) {
  return a.n == b.n && a.mjd2000 == b.mjd2000 && a.latitude_deg == b.latitude_deg && a.longitude_deg == b.longitude_deg &&
         a.radius_m == b.radius_m && a.f_nT == b.f_nT && a.df_nT == b.df_nT && a.b_fgm == b.b_fgm && a.b_nec == b.b_nec &&
         a.q_nec_crf == b.q_nec_crf && a.flags_b == b.flags_b && a.flags_f == b.flags_f && a.flags_selection == b.flags_selection &&
         a.f_error_nT == b.f_error_nT && a.mlt_h == b.mlt_h && a.att_error_mdeg == b.att_error_mdeg && a.b_error == b.b_error &&
         a.counts == b.counts;
}

// Every field of two sample sets, bit for bit.
void expect_same_samples(const std::vector<euler::VectorSample>& a, const std::vector<euler::VectorSample>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].t, b[i].t) << i;
    ASSERT_EQ(a[i].r_itrf_m, b[i].r_itrf_m) << i;
    ASSERT_EQ(a[i].dcm_asc_itrf, b[i].dcm_asc_itrf) << i;
    ASSERT_EQ(a[i].b_model_itrf, b[i].b_model_itrf) << i;
    ASSERT_EQ(a[i].b_fgm, b[i].b_fgm) << i;
    ASSERT_EQ(a[i].mlt_h, b[i].mlt_h) << i;
    ASSERT_EQ(a[i].sza_deg, b[i].sza_deg) << i;
  }
}

}  // namespace

// The day cache (euler/day_geometry.hpp) on the day with attitude gaps: the Euler estimation
// writes it, reads it back and the product reads it, each giving exactly (bit for bit) what
// the rows computed in memory give; a change of anything in its key is a miss.
TEST(ProductDay, TheDayGeometryCacheGivesTheSameRowsAndFollowsItsKey) {
  const Day& d = day();
  const fs::path dir = fs::temp_directory_path() / "fgmcal-test-day-geometry";
  fs::remove_all(dir);
  const std::string file = (dir / "geometry" / "MSS1A_GEO_2023-11-20.bin").string();
  const std::string models = std::string(FGMCAL_SOURCE_DIR) + "/config/models/";
  const std::vector<std::string> model_files{models + "CHAOS-7.18_core.shc", models + "CHAOS-7_static.shc"};
  const auto model = geomag::FieldModel::load(model_files);
  const std::string model_id = euler::model_files_id(model_files);

  // Euler: samples in memory, then with the cache (written), then again (read).
  euler::ScalarByDay scalar;
  scalar[8724] = d.fit.fit.parameters;  // 2023-11-20
  euler::GeometryOptions go;
  go.model_id = model_id;
  euler::GeometryStats st_mem, st_w, st_r;
  const auto mem = euler::build_samples(d.data, scalar, d.pre, model, d.idx, d.t0, d.t0 + 86400.0, go, st_mem);
  go.cache_file = [&](const std::string& date) {
    EXPECT_EQ(date, "2023-11-20");
    return file;
  };
  const auto written = euler::build_samples(d.data, scalar, d.pre, model, d.idx, d.t0, d.t0 + 86400.0, go, st_w);
  EXPECT_EQ(st_w.cache_written, 1u);
  EXPECT_EQ(st_w.cache_read, 0u);
  EXPECT_TRUE(st_w.cache_problems.empty());
  ASSERT_TRUE(fs::exists(file));
  EXPECT_EQ(fs::file_size(file) % 64, 0u);  // header padded to 64 octets, rows of 128
  const auto read = euler::build_samples(d.data, scalar, d.pre, model, d.idx, d.t0, d.t0 + 86400.0, go, st_r);
  EXPECT_EQ(st_r.cache_read, 1u);
  EXPECT_EQ(st_r.cache_written, 0u);
  EXPECT_EQ(st_mem.no_attitude, st_r.no_attitude);
  EXPECT_GT(st_r.no_attitude, 100u);  // the 121 s gap and the thinned stretch (Euler: 1.5 s limit)
  expect_same_samples(mem, written);
  expect_same_samples(mem, read);
  ASSERT_GT(mem.size(), 80000u);

  // The model field of the rows is the reference field: against the synthesis at every 97th
  // sample's GPS position. The interpolation between nodes is within 0.002 nT of the
  // synthesis on a smooth track (test_along_track); here the positions carry the simulated
  // GPS noise (0.5 m per axis), which the interpolation in time smooths and the synthesis
  // follows: with the field's gradient at 450 km (≤ 0.04 nT/m) that is 0.02 nT per σ, so
  // the largest of ~2 700 differences (3 axes, 885 positions) stays below 0.1 nT and their rms below 0.03 nT. A
  // wrong time, position or frame would give differences of nT or more.
  {
    std::vector<geomag::FieldPoint> pts;
    std::vector<double> ts;
    std::vector<std::size_t> at;
    for (std::size_t i = 0; i < read.size(); i += 97) {
      const auto s3 = frames::spherical_from_cartesian(read[i].r_itrf_m);
      pts.push_back({read[i].mjd2000, s3.r / 1000.0, s3.theta, s3.phi});
      ts.push_back(read[i].t);
      at.push_back(i);
    }
    std::vector<std::array<double, 3>> exact(pts.size());
    geomag::EvalOptions eo;
    eo.nmax = go.model_nmax;
    model.evaluate_along_track(pts, ts, exact, 0.0, eo);  // node spacing 0: the synthesis at every point
    double worst = 0.0, ss = 0.0;
    for (std::size_t m = 0; m < at.size(); ++m) {
      for (int k = 0; k < 3; ++k) {
        const double e = read[at[m]].b_model_itrf[k] - exact[m][k];
        worst = std::max(worst, std::abs(e));
        ss += e * e;
      }
    }
    const double rms = std::sqrt(ss / (3.0 * static_cast<double>(at.size())));
    std::printf("model field of the rows against the synthesis at %zu GPS positions: largest %.3f nT, rms %.4f nT\n",
                at.size(), worst, rms);
    EXPECT_LT(worst, 0.1);
    EXPECT_LT(rms, 0.03);
  }

  // The product reads the rows the Euler estimation wrote: the same columns as without them,
  // and with them it needs no attitude or position series (what the products service skips).
  products::DayInputs in = inputs(d, true, d.t0 + 86400.0);
  const auto c_mem = products::compute_day(in, d.t0, d.t0 + 86400.0);
  EXPECT_EQ(c_mem.geometry, "memory");
  in.geometry_file = file;
  in.model = &model;
  in.model_nmax = go.model_nmax;
  in.model_id = model_id;
  in.geometry = products::open_geometry(in, d.t0, d.t0 + 86400.0);
  ASSERT_TRUE(in.geometry);
  const auto c_read = products::compute_day(in, d.t0, d.t0 + 86400.0);
  EXPECT_EQ(c_read.geometry, "read");
  EXPECT_TRUE(same_columns(c_mem, c_read));
  dataset::Dataset bare = d.data;
  bare.asc.clear();
  bare.gps.clear();
  bare.vfm.clear();
  in.data = &bare;
  in.geometry = products::open_geometry(in, d.t0, d.t0 + 86400.0);
  ASSERT_TRUE(in.geometry);
  EXPECT_TRUE(same_columns(c_mem, products::compute_day(in, d.t0, d.t0 + 86400.0)));
  // Rows of another time shift are refused, not applied.
  in.scalar.parameters.time_shift_s += 0.001;
  EXPECT_THROW(products::compute_day(in, d.t0, d.t0 + 86400.0), std::invalid_argument);
  EXPECT_FALSE(products::open_geometry(in, d.t0, d.t0 + 86400.0));

  // Anything of the key changed: a miss, never the old rows.
  const euler::DayGeometry::Spec base = [&] {
    euler::DayGeometry::Spec g;
    g.data = &d.data;
    g.i0 = 0;
    g.i1 = d.data.fgm.size();
    g.t_from = d.t0;
    g.t_to = d.t0 + 86400.0;
    g.time_shift_s = d.fit.fit.parameters.time_shift_s;
    g.model = &model;
    g.model_id = model_id;
    g.file = file;
    g.read_only = true;
    return g;
  }();
  EXPECT_TRUE(euler::DayGeometry(base).cached());
  auto changed = [&](auto edit) {
    euler::DayGeometry::Spec g = base;
    edit(g);
    return euler::DayGeometry(g).cached();
  };
  EXPECT_FALSE(changed([](auto& g) { g.time_shift_s += 1e-9; }));          // δ, bit for bit
  EXPECT_FALSE(changed([](auto& g) { g.model_id[0] ^= 1; }));              // another model file
  EXPECT_FALSE(changed([](auto& g) { g.model_nmax = 59; }));
  EXPECT_FALSE(changed([](auto& g) { g.node_spacing_s = 5.0; }));
  EXPECT_FALSE(changed([](auto& g) { g.i1 -= 1; }));                       // another set of samples
  dataset::Dataset longer = d.data;
  longer.archive_octets += 132;
  EXPECT_FALSE(changed([&](auto& g) { g.data = &longer; }));               // the archive file grew
  dataset::Dataset touched = d.data;
  touched.archive_mtime_ns += 1;
  EXPECT_FALSE(changed([&](auto& g) { g.data = &touched; }));              // or was written again
  // A cut file is a miss too; the Euler estimation then writes it whole again.
  fs::resize_file(file, fs::file_size(file) - 1);
  EXPECT_FALSE(euler::DayGeometry(base).cached());
  euler::GeometryStats st_again;
  const auto again = euler::build_samples(d.data, scalar, d.pre, model, d.idx, d.t0, d.t0 + 86400.0, go, st_again);
  EXPECT_EQ(st_again.cache_written, 1u);
  expect_same_samples(mem, again);
  EXPECT_TRUE(euler::DayGeometry(base).cached());
  // No temporary file is left beside it.
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir / "geometry")) ++entries;
  EXPECT_EQ(entries, 1u);

  // Retention: the day files before the oldest date kept and the temporary files a killed
  // writer left (older than an hour) go; the rest, and every other name, stay.
  const fs::path g = dir / "geometry";
  const auto touch = [&](const std::string& name, std::chrono::hours age) {
    std::ofstream(g / name) << "x";
    fs::last_write_time(g / name, fs::file_time_type::clock::now() - age);
  };
  touch("MSS1A_GEO_2023-11-18.bin", std::chrono::hours(0));
  touch("MSS1A_GEO_2023-11-19.bin", std::chrono::hours(0));
  touch("MSS1A_GEO_2023-11-19.bin.tmp.12345.0", std::chrono::hours(2));  // a writer killed
  touch("MSS1A_GEO_2023-11-20.bin.tmp.12345.1", std::chrono::hours(0));  // a writer at work
  touch("MSS1A_2023-11-01.bin", std::chrono::hours(0));                  // not the cache's
  EXPECT_EQ(euler::prune_geometry_files(g.string(), "2023-11-19"), 2u);
  std::set<std::string> left;
  for (const auto& e : fs::directory_iterator(g)) left.insert(e.path().filename().string());
  EXPECT_EQ(left, (std::set<std::string>{fs::path(file).filename().string(), "MSS1A_GEO_2023-11-19.bin",
                                         "MSS1A_GEO_2023-11-20.bin.tmp.12345.1", "MSS1A_2023-11-01.bin"}));
  EXPECT_EQ(euler::prune_geometry_files((dir / "none").string(), "2023-11-19"), 0u);  // no folder: nothing
  fs::remove_all(dir);
}

namespace {

// What the ICD says each zVariable is: CDF type (as jcdf names it), dimensions, units, VAR_TYPE.
struct Expect {
  const char* name;
  const char* type;
  const char* dims;
  const char* units;
  const char* var_type;
  const char* label;  // LABL_PTR_1
};
// ICD §7.1 (issue 3), in its order.
const Expect kVariables[] = {
    {"Timestamp", "EPOCH", "0:[]", "ms", "support_data", nullptr},
    {"Latitude", "DOUBLE", "0:[]", "deg", "support_data", nullptr},
    {"Longitude", "DOUBLE", "0:[]", "deg", "support_data", nullptr},
    {"Radius", "DOUBLE", "0:[]", "m", "support_data", nullptr},
    {"F", "DOUBLE", "0:[]", "nT", "data", nullptr},
    {"F_error", "DOUBLE", "0:[]", "nT", "data", nullptr},
    {"dF", "DOUBLE", "0:[]", "nT", "data", nullptr},
    {"B_FGM", "DOUBLE", "1:[3]", "nT", "data", "B_FGM_label"},
    {"B_NEC", "DOUBLE", "1:[3]", "nT", "data", "B_NEC_label"},
    {"B_error", "DOUBLE", "1:[3]", "nT", "data", "B_error_label"},
    {"B_NEC_Model", "DOUBLE", "1:[3]", "nT", "support_data", "B_NEC_Model_label"},
    {"q_NEC_CRF", "DOUBLE", "1:[4]", "-", "support_data", "q_NEC_CRF_label"},
    {"Att_error", "DOUBLE", "0:[]", "mdeg", "data", nullptr},
    {"MLT", "DOUBLE", "0:[]", "h", "support_data", nullptr},
    {"Flags_B", "UINT4", "0:[]", "-", "support_data", nullptr},
    {"Flags_F", "UINT4", "0:[]", "-", "support_data", nullptr},
    {"Flags_Selection", "UINT4", "0:[]", "-", "support_data", nullptr},
};
// The label variables and their components.
const std::pair<const char*, std::vector<std::string>> kLabels[] = {
    {"B_FGM_label", {"B_1", "B_2", "B_3"}},
    {"B_NEC_label", {"B_N", "B_E", "B_C"}},
    {"B_NEC_Model_label", {"B_N", "B_E", "B_C"}},
    {"B_error_label", {"dB_1", "dB_2", "dB_3"}},
    {"q_NEC_CRF_label", {"q1", "q2", "q3", "q4"}},
};

}  // namespace

TEST(ProductCdf, TheUsersReaderListsEveryVariableAndAttributeAsMeant) {
  const Day& d = day();
  const auto in = inputs(d, true, d.t0 + 43200.0);
  const auto c = products::compute_day(in, d.t0, d.t0 + 86400.0);
  products::ProductMeta m;
  m.date = "2023-11-20";
  m.calibration_version = 9;
  m.file_version = 7;
  m.generation_date = "2026-01-02T03:04:05.000Z";
  m.input_files = json::array({{{"kind", "telemetry"}, {"name", "MSS1A_2023-11-20.bin"}, {"octets", 123}, {"sha256", std::string(64, 'a')}},
                               {{"kind", "indices"}, {"name", "dst.txt"}, {"sha256", std::string(64, 'b')}}});
  m.scalar = in.scalar;
  m.segments = in.segments;
  m.selection_name = "night";
  m.selection = euler::Selection::preset("night");
  m.model_files = {"CHAOS-7.18_core.shc", "CHAOS-7_static.shc"};
  m.model_nmax = 60;
  const fs::path dir = fs::temp_directory_path() / "fgmcal-test-product-cdf";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string name = products::product_file_name("FGM_LR_1B", m.date, products::kProcessingBaseline, m.file_version, "cdf");
  EXPECT_EQ(name, "MSS1A_FGM_LR_1B_20231120T000000_20231120T235959_0207.cdf");  // baseline 02, file version 07
  EXPECT_THROW(products::product_file_name("FGM_LR_1B", m.date, 2, 100, "cdf"), std::out_of_range);
  EXPECT_THROW(products::product_file_name("FGM_LR_1B", m.date, 2, 0, "cdf"), std::out_of_range);
  const std::string path = (dir / name).string();
  const std::string sha = products::write_product_cdf(path, c, m);
  EXPECT_EQ(sha, sha256::of_file(path));
  EXPECT_FALSE(fs::exists(path + ".part"));

  const test::JcdfListing l = test::jcdf_list(path);
  // Global attributes of ICD §7.3: exactly these, ISTP's then the mission's.
  const std::vector<std::string> kGlobals{
      "Project", "Source_name", "Discipline", "Data_type", "Descriptor", "Data_version", "Logical_file_id", "Logical_source",
      "Logical_source_description", "PI_name", "PI_affiliation", "TEXT", "Instrument_type", "Mission_group", "Generated_by",
      "Generation_date", "Acknowledgement", "Rules_of_use", "Mission", "Satellite", "Instrument", "Product_type",
      "Processing_baseline", "File_version", "Software_version", "Input_files", "Calibration_model", "Scalar_parameters",
      "Euler_angles_deg", "Reference_model", "Selection"};
  for (const auto& g : kGlobals) {
    ASSERT_TRUE(l.globals.count(g)) << g;
    EXPECT_FALSE(l.globals.at(g).empty()) << g;
  }
  EXPECT_EQ(l.globals.size(), kGlobals.size());
  using V = std::vector<std::string>;
  const std::pair<const char*, std::string> kValues[] = {
      {"Project", "MSS-1"},
      {"Source_name", "MSS1A>Macau Science Satellite-1A"},
      {"Discipline", "Space Physics>Magnetospheric Science"},
      {"Data_type", "LR_1B>Low rate level 1b"},
      {"Descriptor", "FGM>Fluxgate Magnetometer"},
      {"Data_version", "0207"},
      {"Logical_file_id", name.substr(0, name.size() - 4)},
      {"Logical_source", "MSS1A_FGM_LR_1B"},
      {"Instrument_type", "Magnetic Fields (space)"},
      {"Mission_group", "MSS"},
      {"Mission", "MSS-1"},
      {"Satellite", "A"},
      {"Instrument", "FGM"},
      {"Product_type", "FGM_LR_1B"},
      {"Processing_baseline", "02"},
      {"File_version", "07"},
  };
  for (const auto& [g, v] : kValues) EXPECT_EQ(l.globals.at(g), V{v}) << g;
  EXPECT_EQ(l.globals.at("Generation_date"), V{m.generation_date});
  EXPECT_EQ(l.globals.at("Input_files"), products::input_file_entries(m));
  for (const auto& e : l.globals.at("Input_files")) EXPECT_NE(e.find(" sha256 "), std::string::npos) << e;
  EXPECT_EQ(l.globals.at("Calibration_model").at(0).rfind("scalar: daily", 0), 0u);
  // Terms not estimated (a daily fit without time shift, temperature or HK terms) are not listed.
  for (const auto& e : l.globals.at("Scalar_parameters"))
    for (const char* t : {"time_shift", "per_degC", "hk_coupling"}) EXPECT_EQ(e.find(t), std::string::npos) << e;
  EXPECT_EQ(l.globals.at("Scalar_parameters"), products::scalar_parameter_entries(m));
  EXPECT_EQ(l.globals.at("Euler_angles_deg").size(), 1u);
  EXPECT_NE(l.globals.at("Euler_angles_deg")[0].find("2023-11-20T00:00:00Z to 2023-11-20T12:00:00Z"), std::string::npos);

  ASSERT_EQ(l.variables.size(), std::size(kVariables) + std::size(kLabels));
  for (std::size_t k = 0; k < std::size(kVariables); ++k) {
    const auto& e = kVariables[k];
    const auto& v = l.variables[k];
    SCOPED_TRACE(e.name);
    EXPECT_EQ(v.name, e.name);
    EXPECT_EQ(v.type, e.type);
    EXPECT_EQ(v.dims, e.dims);
    EXPECT_EQ(v.attrs.at("UNITS"), e.units);
    EXPECT_EQ(v.attrs.at("FIELDNAM"), e.name);
    EXPECT_FALSE(v.attrs.at("CATDESC").empty());
    EXPECT_EQ(v.attrs.at("VAR_TYPE"), e.var_type);
    EXPECT_EQ(v.attrs.at("DISPLAY_TYPE"), "time_series");
    EXPECT_EQ(v.attrs.at("SCALETYP"), "linear");
    if (k == 0) {
      EXPECT_EQ(v.attrs.count("DEPEND_0"), 0u);
    } else {
      EXPECT_EQ(v.attrs.at("DEPEND_0"), "Timestamp");
    }
    if (e.label) {
      EXPECT_EQ(v.attrs.at("LABL_PTR_1"), e.label);
    } else {
      EXPECT_EQ(v.attrs.count("LABL_PTR_1"), 0u);
    }
    EXPECT_EQ(v.attrs.count("VAR_NOTES"), std::string(e.name).rfind("Flags_", 0) == 0 ? 1u : 0u);
    for (const char* a : {"FILLVAL", "VALIDMIN", "VALIDMAX", "FORMAT"}) EXPECT_TRUE(v.attrs.count(a)) << a;
    if (std::string(e.type) == "EPOCH") {
      // −1.0E31 (ICD §7.1), which the CDF library shows as 9999-12-31T23:59:59.999 and jcdf, through
      // Java's long milliseconds, as the earliest date a long holds.
      EXPECT_EQ(v.attrs.at("FILLVAL"), "292269055-12-02T16:47:04.192");
    }
    if (std::string(e.type) == "DOUBLE") {
      EXPECT_EQ(v.attrs.at("FILLVAL"), "-1.0E31");
    }
    if (std::string(e.type) == "UINT4") {
      EXPECT_EQ(v.attrs.at("FILLVAL"), "4294967295");
    }
    ASSERT_EQ(v.records.size(), c.n);
  }
  // The label variables: CHAR, no record variance, one record of the components.
  for (std::size_t k = 0; k < std::size(kLabels); ++k) {
    const auto& [lname, comps] = kLabels[k];
    const auto& v = l.variables[std::size(kVariables) + k];
    SCOPED_TRACE(lname);
    EXPECT_EQ(v.name, lname);
    EXPECT_EQ(v.type, "CHAR");
    EXPECT_EQ(v.dims, "1:[" + std::to_string(comps.size()) + "]");
    EXPECT_EQ(v.attrs.at("VAR_TYPE"), "metadata");
    ASSERT_EQ(v.records.size(), 1u);
    std::string want;
    for (const auto& c1 : comps) want += (want.empty() ? "" : ", ") + c1;
    EXPECT_EQ(v.records[0], want + " }");  // jcdf prints an array of strings as { a, b, c }
  }
  // Each flag bit's meaning in VAR_NOTES (one line per bit; the listing shows them whole).
  for (const char* line : {"bit 0 (1): no attitude", "bit 5 (32): no position", "bit 0 (1): no CDSM sample",
                           "bit 4 (16): magnetic local time outside the night window"})
    EXPECT_NE(l.raw.find(line), std::string::npos) << line;
  // Every value, as the reader gives it back (Java prints doubles so that they parse back exactly).
  auto col = [&](const char* n, const std::vector<double>& x, std::size_t width) {
    const auto& v = l.var(n);
    for (std::size_t i = 0; i < c.n; ++i) {
      const auto got = test::jcdf_numbers(v.records[i]);
      ASSERT_EQ(got.size(), width) << n << " " << i;
      for (std::size_t k = 0; k < width; ++k) ASSERT_EQ(got[k], x[width * i + k]) << n << " row " << i;
    }
  };
  col("Latitude", c.latitude_deg, 1);
  col("Longitude", c.longitude_deg, 1);
  col("Radius", c.radius_m, 1);
  col("F", c.f_nT, 1);
  col("F_error", c.f_error_nT, 1);
  col("dF", c.df_nT, 1);
  col("B_FGM", c.b_fgm, 3);
  col("B_NEC", c.b_nec, 3);
  col("B_error", c.b_error, 3);
  col("B_NEC_Model", c.b_nec_model, 3);
  col("q_NEC_CRF", c.q_nec_crf, 4);
  col("Att_error", c.att_error_mdeg, 1);
  col("MLT", c.mlt_h, 1);
  for (const auto& [n, x] :
       {std::pair{"Flags_B", &c.flags_b}, std::pair{"Flags_F", &c.flags_f}, std::pair{"Flags_Selection", &c.flags_selection}}) {
    const auto& v = l.var(n);
    for (std::size_t i = 0; i < c.n; ++i) ASSERT_EQ(v.records[i], std::to_string((*x)[i])) << n << " row " << i;
  }
  // Timestamps: jcdf prints CDF_EPOCH to the millisecond; the samples are on whole seconds.
  const auto& ts = l.var("Timestamp");
  for (std::size_t i = 0; i < c.n; i += 577) {
    const std::string iso = ts.records[i] + "Z";
    EXPECT_EQ(time::TaiTime::parse_iso_utc(iso).iso_utc(3), time::TaiTime::from_mjd2000_utc(c.mjd2000[i]).iso_utc(3)) << i;
  }
  // The same inputs give the same bytes.
  fs::create_directories(dir / "again");
  EXPECT_EQ(products::write_product_cdf((dir / "again" / name).string(), c, m), sha);

  // The calibration product beside it, read the same way.
  m.product_file = name;
  m.product_sha256 = sha;
  const std::string cal = (dir / products::product_file_name("FGM_CAL_1B", m.date, 2, 7, "cdf")).string();
  products::write_calibration_cdf(cal, c, m);
  const test::JcdfListing lc = test::jcdf_list(cal);
  EXPECT_EQ(lc.globals.at("Product_file"), std::vector<std::string>{name});
  EXPECT_EQ(lc.globals.at("Logical_source"), V{"MSS1A_FGM_CAL_1B"});
  // The same global attributes as the product's (ICD §7.4), and the product it goes with.
  for (const auto& g : kGlobals) EXPECT_TRUE(lc.globals.count(g)) << g;
  EXPECT_EQ(lc.globals.size(), kGlobals.size() + 2);  // + Product_file, Product_sha256
  EXPECT_EQ(lc.globals.at("Product_sha256"), V{sha});
  // Every variable with ISTP's attributes; the day's record and one per Euler segment.
  for (const auto& v : lc.variables) {
    SCOPED_TRACE(v.name);
    for (const char* a : {"FIELDNAM", "CATDESC", "UNITS", "VAR_TYPE", "FILLVAL", "VALIDMIN", "VALIDMAX", "FORMAT",
                          "DISPLAY_TYPE", "SCALETYP"})
      EXPECT_TRUE(v.attrs.count(a)) << a;
    if (v.name != "Day" && v.name != "Segment_start") {
      EXPECT_TRUE(v.attrs.count("DEPEND_0"));
    }
    const bool per_segment = v.name == "Segment_start" || (v.attrs.count("DEPEND_0") && v.attrs.at("DEPEND_0") == "Segment_start");
    EXPECT_EQ(v.records.size(), per_segment ? m.segments.size() : 1u);
  }
  EXPECT_EQ(lc.globals.at("Data_version"), V{"0207"});
  // Terms not estimated: FILLVAL, never 0 ± 0 (ICD §7.4), in the CDF; null in the JSON.
  for (const char* t : {"Time_shift", "Time_shift_sigma", "Scale_per_degC", "Scale_per_degC_sigma", "Offset_per_degC",
                        "Offset_per_degC_sigma", "HK_coupling", "HK_coupling_sigma"})
    for (const double x : test::jcdf_numbers(lc.var(t).records.at(0))) EXPECT_EQ(x, products::kFillDouble) << t;
  const auto off = test::jcdf_numbers(lc.var("Offsets").records.at(0));
  for (int k = 0; k < 3; ++k) EXPECT_EQ(off[k], d.fit.fit.parameters.offsets_nT[k]);
  const auto sig = test::jcdf_numbers(lc.var("Offsets_sigma").records.at(0));
  for (int k = 0; k < 3; ++k) EXPECT_EQ(sig[k], d.fit.fit.sigma.offsets_nT[k]);
  const auto eu = test::jcdf_numbers(lc.var("Euler_angles").records.at(0));
  for (int k = 0; k < 3; ++k) EXPECT_EQ(eu[k], m.segments[0].euler_deg[k]);
  EXPECT_EQ(lc.var("Euler_angles").attrs.at("DEPEND_0"), "Segment_start");
  EXPECT_EQ(lc.var("HK_coupling").dims, "2:[3,5]");
  const json cj = products::calibration_json(c, m);
  EXPECT_EQ(cj["scalar"]["offsets_nT"][0].get<double>(), d.fit.fit.parameters.offsets_nT[0]);
  EXPECT_EQ(cj["product"]["rows"].get<std::size_t>(), c.n);
  EXPECT_EQ(cj["processing_baseline"], "02");
  EXPECT_EQ(cj["file_version"], "07");
  for (const char* t : {"time_shift_s", "time_shift_sigma_s", "scale_per_degC", "offset_nT_per_degC", "hk_coupling_nT"})
    EXPECT_TRUE(cj["scalar"][t].is_null()) << t;
  fs::remove_all(dir);
}

TEST(ProductCsv, SameRowsFlagsAndRealF) {
  const Day& d = day();
  const auto c = products::compute_day(inputs(d, true, d.t0 + 86400.0), d.t0, d.t0 + 86400.0);
  products::ProductMeta m;
  m.date = "2023-11-20";
  m.calibration_version = 1;
  m.scalar = inputs(d, true, 0).scalar;
  m.selection = euler::Selection::preset("night");
  const fs::path p = fs::temp_directory_path() / "fgmcal-test-product.csv";
  products::write_product_csv(p.string(), c, m);
  std::ifstream in(p);
  std::string line;
  std::size_t rows = 0, comments = 0;
  bool header = false;
  while (std::getline(in, line)) {
    if (line[0] == '#') {
      ++comments;
      continue;
    }
    if (!header) {
      // ICD §7.1's variables in their order, vectors by component (q1..q4: q4 the scalar part).
      EXPECT_EQ(line, "Timestamp,Latitude,Longitude,Radius,F,F_error,dF,B_FGM_1,B_FGM_2,B_FGM_3,B_N,B_E,B_C,B_error_1,"
                      "B_error_2,B_error_3,B_N_Model,B_E_Model,B_C_Model,q1,q2,q3,q4,Att_error,MLT,Flags_B,Flags_F,"
                      "Flags_Selection");
      header = true;
      continue;
    }
    const auto f = test::split(line, ',');
    ASSERT_EQ(f.size(), 28u);
    // Each column as the CDF's, printed to 0.1 pT (nT columns), 1e-5 deg, 1 cm, 1e-10 (q), or FILLVAL.
    auto near = [&](std::size_t k, double want, double tol) {
      if (want == products::kFillDouble) {
        EXPECT_EQ(f[k], "-1.0E31") << "row " << rows << " column " << k;
      } else {
        EXPECT_NEAR(std::stod(f[k]), want, tol) << "row " << rows << " column " << k;
      }
    };
    near(1, c.latitude_deg[rows], 5e-6);
    near(3, c.radius_m[rows], 5e-3);
    near(4, c.f_nT[rows], 5e-5);
    near(5, c.f_error_nT[rows], 5e-5);
    near(6, c.df_nT[rows], 5e-5);
    for (int k = 0; k < 3; ++k) {
      near(7 + k, c.b_fgm[3 * rows + k], 5e-5);
      near(10 + k, c.b_nec[3 * rows + k], 5e-5);
      near(13 + k, c.b_error[3 * rows + k], 5e-5);
      near(16 + k, c.b_nec_model[3 * rows + k], 5e-5);
    }
    for (int k = 0; k < 4; ++k) near(19 + k, c.q_nec_crf[4 * rows + k], 5e-11);
    near(23, c.att_error_mdeg[rows], 5e-5);
    near(24, c.mlt_h[rows], 5e-5);
    EXPECT_EQ(std::stoul(f[25]), c.flags_b[rows]);
    EXPECT_EQ(std::stoul(f[26]), c.flags_f[rows]);
    EXPECT_EQ(std::stoul(f[27]), c.flags_selection[rows]);
    ++rows;
  }
  EXPECT_EQ(rows, c.n);
  EXPECT_GE(comments, 3u);
  fs::remove(p);
}

// docs/products.md's worked example, as a Swarm user would run it: its numpy function applied to
// q_NEC_CRF and B_NEC of a product (the CSV twin: the same columns) gives, on every row with an
// attitude, B_FGM taken to the CRF through the Euler angles and the star-tracker quaternion.
TEST(ProductDocs, TheWorkedRotationExampleGivesTheCrfField) {
  const Day& d = day();
  const auto c = products::compute_day(inputs(d, true, d.t0 + 86400.0), d.t0, d.t0 + 86400.0);
  products::ProductMeta m;
  m.date = "2023-11-20";
  m.scalar = inputs(d, true, 0).scalar;
  m.selection = euler::Selection::preset("night");
  const fs::path dir = fs::temp_directory_path() / "fgmcal-test-product-docs";
  fs::remove_all(dir);
  fs::create_directories(dir);
  products::write_product_csv((dir / "day.csv").string(), c, m);
  // The function, as the documentation gives it.
  std::ifstream doc(std::string(FGMCAL_SOURCE_DIR) + "/docs/products.md");
  std::string text((std::istreambuf_iterator<char>(doc)), {}), code;
  const auto a = text.find("import numpy as np\n\ndef nec_to_crf");
  ASSERT_NE(a, std::string::npos) << "docs/products.md has no nec_to_crf example";
  code = text.substr(a, text.find("```", a) - a);
  std::ofstream(dir / "rotate.py") << code << R"(
import sys
lines = [l for l in open(sys.argv[1]) if not l.startswith("#")]
rows = np.genfromtxt(lines, delimiter=",", names=True, dtype=None, encoding="ascii")
q = np.column_stack([rows[k] for k in ("q1", "q2", "q3", "q4")])
b = np.column_stack([rows[k] for k in ("B_N", "B_E", "B_C")])
ok = (rows["Flags_B"] & 33) == 0  # attitude and position
out = nec_to_crf(q[ok], b[ok])
np.savetxt(sys.argv[2], np.column_stack([np.nonzero(ok)[0], out]), fmt="%.17g")
)";
  const auto r = test::run_command("/usr/bin/python3 " + (dir / "rotate.py").string() + " " + (dir / "day.csv").string() + " " +
                                       (dir / "crf.txt").string(),
                                   false);
  ASSERT_EQ(r.status, 0) << r.out;
  const auto e = d.truth["euler_deg"].get<std::array<double, 3>>();
  const euler::Mat3 RE = rotation::dcm_from_euler323_deg(e);
  std::ifstream in(dir / "crf.txt");
  std::size_t n = 0;
  double worst = 0.0;
  for (double row, x, y, z; in >> row >> x >> y >> z;) {
    const auto i = static_cast<std::size_t>(row);
    const double t = d.data.fgm[i].t;
    const auto& s = d.data.asc[dataset::lower_index(d.data.asc, t - 1e-6)];
    if (std::abs(s.t - t) > 1e-6) continue;  // interpolated attitude: compared above, in ProductDay
    const euler::Mat3 Rq = rotation::dcm_from_quaternion({s.q[0], s.q[1], s.q[2], s.q[3]});
    const euler::Vec3 want = Rq.transpose() * RE.transpose() * euler::Vec3(c.b_fgm[3 * i], c.b_fgm[3 * i + 1], c.b_fgm[3 * i + 2]);
    worst = std::max(worst, (euler::Vec3(x, y, z) - want).cwiseAbs().maxCoeff());
    ++n;
  }
  std::printf("the documentation's rotation on %zu rows: largest difference %.2e nT\n", n, worst);
  EXPECT_GT(n, 80000u);
  // B_NEC and q are printed to 0.1 pT and 1e-10 in the CSV: 50 µT × 4e-10 + 5e-5 nT < 1e-4 nT.
  EXPECT_LT(worst, 1e-4);
  fs::remove_all(dir);
}
