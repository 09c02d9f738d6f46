// Spline scalar calibration at mission scale: `days` days of pairs at 1 Hz
// (201 days: 17.4 M pairs, the source paper's period) fitted with cubic
// B-splines, knots K days apart, on every core. The pairs are synthetic (the
// field turning over all directions along a 5600 s orbit, |B| 20–50 µT,
// sensitivities drifting by 100 ppm, noise as in the simulator): what is
// measured is the fit, not the decoding. Prints the fit's wall time and the
// process's peak resident memory.
//
// Usage: bench-spline [days=201] [knot_days=10]
#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "fgmcal/dataset/dataset.hpp"
#include "fgmcal/spline/scalar_spline.hpp"

using namespace fgmcal;

int main(int argc, char** argv) {
  const int days = argc > 1 ? std::atoi(argv[1]) : 201;
  const double knots = argc > 2 ? std::atof(argv[2]) : 10.0;
  const double t0 = dataset::day_start_tai(8700.0), pi = std::acos(-1.0);
  const auto n = static_cast<std::size_t>(days) * 86400u;
  spline::PairColumns pairs;
  pairs.reserve(n);
  std::mt19937 rng(1);
  std::normal_distribution<double> g(0.0, 1.0);
  const double S0[3] = {0.9997, 0.9992, 0.9993}, b[3] = {-39.53, -1.54, -4.08};
  for (std::size_t i = 0; i < n; ++i) {
    const double s = static_cast<double>(i), day = s / 86400.0;
    const double ph = 2 * pi * s / 5600.0, ph2 = 2 * pi * s / 86400.0;
    double d[3] = {std::cos(ph) * std::cos(3 * ph2), std::sin(ph), std::cos(ph) * std::sin(3 * ph2) + 0.3};
    const double nd = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    const double mag = 35000.0 + 15000.0 * std::sin(2 * ph + 0.3);
    calib::ScalarPair p;
    p.t = t0 + s;
    for (int a = 0; a < 3; ++a)
      p.f_nT[a] = S0[a] * (1.0 - 1e-4 * day / days) * mag * d[a] / nd + b[a] + 0.1 * g(rng);
    p.b_cdsm_nT = mag + 0.05 * g(rng);
    pairs.append(p);
  }
  spline::ScalarSplineOptions o;
  o.knot_spacing_days = knots;
  const auto a = std::chrono::steady_clock::now();
  const auto r = spline::calibrate_scalar_spline(pairs, t0, t0 + days * 86400.0, o).fit;
  const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count();
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  std::printf("spline scalar calibration: %d days, %zu pairs, knots %.2f days apart (%d intervals): %.1f s, "
              "%d robust-scale solves, %d solver iterations, rms %.4f nT, peak memory %.0f MB, %s\n",
              days, pairs.size(), r.grid.spacing() / 86400.0, r.grid.intervals(), sec, r.outer_iterations,
              r.solver_iterations, r.rms, ru.ru_maxrss / 1024.0, r.usable ? "usable" : r.reason.c_str());
  return r.usable ? 0 : 1;
}
