// Field synthesis speed, one thread: fgmcal's batch evaluation against
// GeographicLib's SphericalHarmonic (Schmidt normalisation) on the same
// coefficients and the same Earth-fixed Cartesian points, for degree 13 and
// 20, along-track series and random points. Prints points per second and the
// ratio, plus the largest difference between the two (a check that both
// compute the same field).
//
// Usage: bench-synthesis [--points N] [--seconds S]
#include <GeographicLib/SphericalHarmonic.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "fgmcal/core/frames.hpp"
#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/geomag/io.hpp"

namespace {

using namespace fgmcal;
using Clock = std::chrono::steady_clock;

struct Points {
  std::vector<frames::Vec3> x_km;  // Earth-fixed Cartesian
  double mjd2000 = 8766.0;
};

// A 450 km, 41° circular orbit sampled at 1 Hz in an Earth-fixed frame
// (Earth rotation by a uniform spin is enough for a benchmark's geometry).
Points along_track(std::size_t n) {
  Points p;
  const double r = 6378.137 + 450.0, w = 2.0 * frames::kPi / 5616.0, we = 7.2921150e-5, inc = 41.0 * frames::kDegToRad;
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i), u = w * t, l = -we * t;
    const frames::Vec3 xi(r * std::cos(u), r * std::sin(u) * std::cos(inc), r * std::sin(u) * std::sin(inc));
    p.x_km.emplace_back(std::cos(l) * xi.x() - std::sin(l) * xi.y(), std::sin(l) * xi.x() + std::cos(l) * xi.y(), xi.z());
  }
  return p;
}

Points random_points(std::size_t n) {
  Points p;
  std::mt19937 rng(1);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> rr(6371.2, 7000.0);
  for (std::size_t i = 0; i < n; ++i) {
    frames::Vec3 v(g(rng), g(rng), g(rng));
    p.x_km.push_back(rr(rng) * v.normalized());
  }
  return p;
}

template <class F>
double points_per_second(std::size_t n, double min_seconds, F&& run) {
  double best = 0.0;
  for (int rep = 0; rep < 5; ++rep) {
    std::size_t done = 0;
    const auto t0 = Clock::now();
    double el = 0.0;
    do {
      run();
      done += n;
      el = std::chrono::duration<double>(Clock::now() - t0).count();
    } while (el < min_seconds / 5.0);
    best = std::max(best, static_cast<double>(done) / el);
  }
  return best;
}

struct Result {
  double ours, theirs, max_diff_nT;
};

Result compare(const std::vector<double>& gh, int nmax, const Points& pts, double seconds) {
  // fgmcal: a static model of these coefficients, evaluated as a batch from Cartesian input.
  geomag::ShModel m;
  m.name = "bench";
  m.nmax = nmax;
  m.tdep = geomag::PiecewisePolynomial::constant(std::vector<double>(gh.begin(), gh.begin() + geomag::coefficient_count(nmax)));
  const geomag::FieldModel model({m});
  const std::size_t n = pts.x_km.size();
  std::vector<geomag::FieldPoint> fp(n);
  std::vector<geomag::FieldRtp> out(n);
  auto ours = [&] {
    for (std::size_t i = 0; i < n; ++i) {
      const frames::Spherical s = frames::spherical_from_cartesian(pts.x_km[i]);
      fp[i] = {pts.mjd2000, s.r, s.theta, s.phi};
    }
    model.evaluate(fp, out);
  };
  // GeographicLib: column-major C (n, m ≥ 0) and S (m ≥ 1); V = Σ (a/r)^{n+1}(C cos + S sin)P,
  // so B = −a ∇V in the same Cartesian frame.
  std::vector<double> C((nmax + 1) * (nmax + 2) / 2, 0.0), S(nmax * (nmax + 1) / 2, 0.0);
  for (int mm = 0; mm <= nmax; ++mm) {
    for (int nn = std::max(mm, 1); nn <= nmax; ++nn) {
      const int k = mm * nmax - mm * (mm - 1) / 2 + nn;
      C[k] = gh[geomag::coefficient_index(nn, mm)];
      if (mm > 0) S[k - (nmax + 1)] = gh[geomag::coefficient_index(nn, -mm)];
    }
  }
  const GeographicLib::SphericalHarmonic sh(C, S, nmax, geomag::kReferenceRadiusKm, GeographicLib::SphericalHarmonic::SCHMIDT);
  std::vector<frames::Vec3> gl(n);
  auto theirs = [&] {
    for (std::size_t i = 0; i < n; ++i) {
      double gx, gy, gz;
      sh(pts.x_km[i].x(), pts.x_km[i].y(), pts.x_km[i].z(), gx, gy, gz);
      gl[i] = frames::Vec3(gx, gy, gz) * (-geomag::kReferenceRadiusKm);
    }
  };
  const double po = points_per_second(n, seconds, ours);
  const double pt = points_per_second(n, seconds, theirs);
  double worst = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const frames::Spherical s = frames::spherical_from_cartesian(pts.x_km[i]);
    const frames::Vec3 nec = frames::dcm_nec_from_itrf(s) * gl[i];
    worst = std::max({worst, std::abs(nec.x() + out[i].theta), std::abs(nec.y() - out[i].phi),
                      std::abs(nec.z() + out[i].r)});
  }
  return {po, pt, worst};
}

}  // namespace

int main(int argc, char** argv) {
  std::size_t n = 20000;
  double seconds = 2.0;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--points")) n = std::strtoul(argv[i + 1], nullptr, 10);
    if (!std::strcmp(argv[i], "--seconds")) seconds = std::strtod(argv[i + 1], nullptr);
  }
  const std::string path = std::string(FGMCAL_SOURCE_DIR) + "/config/models/CHAOS-7.18_core.shc";
  const auto core = geomag::read_shc(path);
  const std::vector<double> gh = core.coefficients(8766.0);  // CHAOS-7.18 core on 2024-01-01
  std::printf("field synthesis, one thread, %zu points per batch, CHAOS-7.18 core coefficients\n", n);
  std::printf("%-12s %-7s %16s %16s %8s %14s\n", "points", "degree", "fgmcal [pt/s]", "GeographicLib", "ratio", "max |dB| [nT]");
  const Points track = along_track(n), rnd = random_points(n);
  for (const auto& [name, pts] : {std::pair{"along-track", &track}, std::pair{"random", &rnd}}) {
    for (const int deg : {13, 20}) {
      const Result r = compare(gh, deg, *pts, seconds);
      std::printf("%-12s %-7d %16.0f %16.0f %8.2f %14.2e\n", name, deg, r.ours, r.theirs, r.ours / r.theirs, r.max_diff_nT);
    }
  }
  // The real along-track case: time-dependent CHAOS core + static to degree 60, 1 Hz.
  const geomag::FieldModel chaos = geomag::FieldModel::load(
      {path, std::string(FGMCAL_SOURCE_DIR) + "/config/models/CHAOS-7_static.shc"});
  std::vector<geomag::FieldPoint> fp(n);
  std::vector<geomag::FieldRtp> out(n);
  for (std::size_t i = 0; i < n; ++i) {
    const frames::Spherical s = frames::spherical_from_cartesian(track.x_km[i]);
    fp[i] = {8766.0 + static_cast<double>(i) / 86400.0, s.r, s.theta, s.phi};
  }
  geomag::EvalOptions o;
  o.nmax = 60;
  const double pps = points_per_second(n, seconds, [&] { chaos.evaluate(fp, out, o); });
  std::printf("along-track, CHAOS-7.18 core (time-dependent) + CHAOS-7 static to degree 60: %.0f points/s (%.1f ms per day at 1 Hz)\n",
              pps, 86400.0 / pps * 1e3);
  // The same track from nodes 10 s apart and cubic interpolation (what the Euler geometry uses;
  // ≤ 0.005 nT against exact synthesis, tests/functional/test_along_track.cpp).
  std::vector<double> ts(n);
  for (std::size_t i = 0; i < n; ++i) ts[i] = static_cast<double>(i);
  std::vector<std::array<double, 3>> xyz(n);
  const double ipps = points_per_second(n, seconds, [&] { chaos.evaluate_along_track(fp, ts, xyz, 10.0, o); });
  std::vector<geomag::FieldRtp> interp(n);
  chaos.evaluate_along_track(fp, ts, interp, 10.0, o);
  double worst = 0.0;
  for (std::size_t i = 0; i < n; ++i)
    worst = std::max(worst, std::hypot(out[i].r - interp[i].r, out[i].theta - interp[i].theta, out[i].phi - interp[i].phi));
  std::printf("along-track from nodes 10 s apart, cubic between (Earth-fixed x, y, z as the Euler geometry takes it): %.0f points/s (%.1f ms per day at 1 Hz), max |dB| %.1e nT\n",
              ipps, 86400.0 / ipps * 1e3, worst);
  return 0;
}
