// Joint-inversion speed: 80 000 selected observations (MSS-1 vectors, Swarm
// vectors and polar scalars, about 210 000 values) at N_IN = 19, N_EX = 3 with
// the Dst terms and one set of Euler angles (420 parameters), from an
// IGRF-13-like start 20 nT and 0.05° away, to convergence, on the threads
// given (default 2). Prints the wall time and the peak memory of the process.
#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>

#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/invert/synthetic.hpp"
#include "fgmcal/core/frames.hpp"

using namespace fgmcal;

int main(int argc, char** argv) {
  std::size_t n = 80000;
  int threads = 2;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--observations") n = std::strtoul(argv[i + 1], nullptr, 10);
    else if (a == "--threads") threads = std::atoi(argv[i + 1]);
  }
  const std::string dir = std::string(FGMCAL_SOURCE_DIR) + "/config/models/";
  const geomag::FieldModel chaos = geomag::FieldModel::load({dir + "CHAOS-7.18_core.shc"});
  const double epoch = 8720.0;  // 2023-11-15
  geomag::EvalOptions eo;
  eo.nmax = 19;
  invert::SyntheticTruth t;
  t.internal_degree = 19;
  t.external_degree = 3;
  t.internal = chaos.coefficients(geomag::Source::internal, epoch, eo);
  t.external.assign(geomag::coefficient_count(3), 0.0);
  t.external[0] = 18.0;
  t.dst_coefficients = {-0.85, 0.04, -0.03};
  const double d2r = fgmcal::frames::kDegToRad;
  t.euler_rad = {{89.93 * d2r, 55.33 * d2r, 0.41 * d2r}};
  const auto obs = invert::synthetic_observations(t, {n, 0.3, 0.005, 42});
  invert::SolverOptions o;
  o.threads = threads;
  invert::Start s;
  s.internal = t.internal;
  for (std::size_t k = 0; k < s.internal.size(); ++k) s.internal[k] += (k % 2 ? 20.0 : -20.0) / (1 + k / 20);
  s.euler_rad = {{t.euler_rad[0][0] + 0.05 * d2r, t.euler_rad[0][1] - 0.05 * d2r, t.euler_rad[0][2] + 0.05 * d2r}};
  const auto a = std::chrono::steady_clock::now();
  const invert::Solution sol = invert::solve(obs, o, s);
  const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count();
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  double worst = 0;
  for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(sol.parameters[sol.layout.euler_at(0) + k] - t.euler_rad[0][k]) / d2r * 3600.0);
  std::printf("joint inversion: %zu observations (%zu values), %d parameters, %d threads: %s in %d iterations, "
              "%.2f s to convergence, peak memory %.0f MB; largest angle error %.3f arcsec\n",
              obs.size(), sol.n_data, sol.layout.size(), threads, sol.converged ? "converged" : "NOT converged",
              sol.iterations, sec, ru.ru_maxrss / 1024.0, worst);
  return sol.converged ? 0 : 1;
}
