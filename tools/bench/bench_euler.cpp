// Euler estimation speed, one thread: one simulated day at 1 Hz — geometry
// chain for 86 400 samples (CHAOS-7.18 core n ≤ 20 + CHAOS-7 static to
// n = 60 at every sample), selection and the fit with the external terms.
#include <chrono>
#include <cstdio>
#include <filesystem>

#include "fgmcal/euler/run.hpp"
#include "fgmcal/sim/simulator.hpp"

using namespace fgmcal;

int main() {
  const auto dir = std::filesystem::temp_directory_path() / "fgmcal-bench-euler";
  std::filesystem::remove_all(dir);
  sim::SimulationRequest r;
  r.start_date = "2023-11-20";
  r.days = 1;
  r.out_dir = dir.string();
  r.model_dir = std::string(FGMCAL_SOURCE_DIR) + "/config/models";
  r.scenario.swarm.enabled = false;
  sim::simulate(r);
  const auto data = dataset::load({(dir / "telemetry").string()});
  const auto pre = auxdata::Preflight::read((dir / "preflight.json").string());
  auxdata::GeomagneticIndices idx;
  idx.add_folder((dir / "indices").string());
  const std::string m = std::string(FGMCAL_SOURCE_DIR) + "/config/models/";
  const auto model = geomag::FieldModel::load({m + "CHAOS-7.18_core.shc", m + "CHAOS-7_static.shc"});
  const auto scalar = calib::parameters_by_day(calib::calibrate_days(data, pre, {}));
  const double day = time::TaiTime::parse_iso_utc(r.start_date).mjd2000_utc();
  euler::RunOptions o;
  o.euler.external_dst = true;
  double best = 1e30;
  euler::SegmentResult seg;
  for (int k = 0; k < 3; ++k) {
    const auto a = std::chrono::steady_clock::now();
    seg = euler::run_segment(data, scalar, pre, model, idx, day, day + 1.0, o, nullptr, nullptr, nullptr);
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count());
  }
  std::printf("Euler estimation, one day at 1 Hz: %zu samples (%zu selected) in %.0f ms: geometry, model n<=60, selection, fit; %s\n",
              seg.geometry.built, seg.fit.n_used, best * 1e3, seg.fit.usable ? "usable" : seg.fit.reason.c_str());
  std::filesystem::remove_all(dir);
  return 0;
}
