// Scalar calibration speed, one thread: one simulated day at 1 Hz (86 400
// pairs) and one at 50 Hz (4.32 M pairs), pairing excluded. Prints ms per
// day and pairs per second.
//
// Usage: bench-scalar [--no-50hz]
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "fgmcal/calib/pairing.hpp"
#include "fgmcal/calib/scalar.hpp"
#include "fgmcal/sim/simulator.hpp"

using namespace fgmcal;

namespace {
void bench(double rate, int reps) {
  const auto dir = std::filesystem::temp_directory_path() / ("fgmcal-bench-scalar-" + std::to_string(static_cast<int>(rate)));
  std::filesystem::remove_all(dir);
  sim::SimulationRequest r;
  r.start_date = "2023-11-20";
  r.days = 1;
  r.out_dir = dir.string();
  r.rate_hz = rate;
  r.model_dir = std::string(FGMCAL_SOURCE_DIR) + "/config/models";
  r.scenario.swarm.enabled = false;
  sim::simulate(r);
  const auto data = dataset::load({(dir / "telemetry").string()});
  const auto pre = auxdata::Preflight::read((dir / "preflight.json").string());
  calib::PairingStats st;
  const double t0 = dataset::day_start_tai(time::TaiTime::parse_iso_utc(r.start_date).mjd2000_utc());
  const auto pairs = calib::pair_scalar(data, pre, t0, t0 + 86400.0, false, {}, st);
  double best = 1e30;
  calib::ScalarResult res;
  for (int k = 0; k < reps; ++k) {
    const auto a = std::chrono::steady_clock::now();
    res = calib::calibrate_scalar(pairs);
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count());
  }
  std::printf("scalar calibration, one day at %g Hz: %zu pairs in %.1f ms (%.2f M pairs/s), %d iterations, rms %.4f nT, %s\n",
              rate, pairs.size(), best * 1e3, pairs.size() / best / 1e6, res.iterations, res.rms_nT,
              res.usable ? "usable" : res.reason.c_str());
  std::filesystem::remove_all(dir);
}
}  // namespace

int main(int argc, char** argv) {
  bench(1.0, 7);
  if (!(argc > 1 && std::strcmp(argv[1], "--no-50hz") == 0)) bench(50.0, 2);
  return 0;
}
