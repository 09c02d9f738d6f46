// Product speed and memory, one thread: the ICD §7 CDF of one simulated day
// at 1 Hz and at 50 Hz, from the day's telemetry file to the renamed file.
// Prints the time to read the telemetry, to make the rows and flags, to
// write the CDF, their total, and the peak resident memory of the process
// (the simulation runs in a child process, so it does not count).
//
// Usage: bench-products [--no-50hz]
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "fgmcal/calib/daily.hpp"
#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/products/day.hpp"
#include "fgmcal/products/files.hpp"
#include "fgmcal/sim/simulator.hpp"

using namespace fgmcal;
namespace fs = std::filesystem;

namespace {

double seconds_since(std::chrono::steady_clock::time_point a) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count();
}

long peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024;
}

void bench(double rate) {
  const fs::path dir = fs::temp_directory_path() / ("fgmcal-bench-products-" + std::to_string(static_cast<int>(rate)));
  fs::remove_all(dir);
  if (const pid_t pid = fork(); pid == 0) {
    sim::SimulationRequest r;
    r.start_date = "2023-11-20";
    r.days = 1;
    r.out_dir = dir.string();
    r.rate_hz = rate;
    r.model_dir = std::string(FGMCAL_SOURCE_DIR) + "/config/models";
    r.scenario.swarm.enabled = false;
    sim::simulate(r);
    _exit(0);
  } else {
    int st = 0;
    waitpid(pid, &st, 0);
  }
  const std::string tm = (dir / "telemetry" / "MSS1A_TM_20231120.bin").string();
  const auto pre = auxdata::Preflight::read((dir / "preflight.json").string());
  auxdata::GeomagneticIndices idx;
  idx.add_folder((dir / "indices").string());
  const double t0 = time::TaiTime::parse_iso_utc("2023-11-20").seconds_since_1958();

  auto a = std::chrono::steady_clock::now();
  const dataset::Dataset data = dataset::load({tm});
  const double t_load = seconds_since(a);
  // The calibration applied (not part of the product's cost: it is made by the scalar service).
  const auto fit = calib::calibrate_day(data, pre, {}, time::TaiTime::parse_iso_utc("2023-11-20").mjd2000_utc());

  products::DayInputs in;
  in.data = &data;
  in.preflight = &pre;
  in.indices = &idx;
  in.scalar.date = "2023-11-20";  // the day's own daily fit, no curve
  in.scalar.parameters = fit.fit.parameters;
  in.scalar.sigma = fit.fit.sigma;
  // The applicability rule's decision for it, so that the rows carry B_error as in the pipeline.
  {
    const calib::ScalarModel model(calib::ScalarOptions{});
    const Eigen::VectorXd sd = model.pack(fit.fit.sigma).cwiseAbs();
    in.scalar.history.metric = Eigen::MatrixXd::Identity(9, 9);
    in.scalar.history.fits.push_back({t0, t0 + 86400.0, model.pack(fit.fit.parameters), sd.cwiseAbs2().asDiagonal()});
    in.scalar.decision = products::decide(in.scalar.history, t0, t0 + 86400.0);
  }
  in.segments.push_back({t0, t0 + 86400.0, "2023-11-20T00:00:00Z", "2023-11-21T00:00:00Z", {89.93, 55.33, 0.41}, {0.1, 0.1, 0.1}});
  in.selection = euler::Selection::preset("night");
  // The reference model of config/mss1a.json, for B_NEC_Model: here without the day's geometry
  // cache (the products service's miss), so the rows' model field is synthesised too.
  const std::string models = std::string(FGMCAL_SOURCE_DIR) + "/config/models/";
  const auto model = geomag::FieldModel::load({models + "CHAOS-7.18_core.shc", models + "CHAOS-7_static.shc"});
  in.model = &model;
  in.model_nmax = 60;
  a = std::chrono::steady_clock::now();
  const products::DayColumns c = products::compute_day(in, t0, t0 + 86400.0);
  const double t_rows = seconds_since(a);

  products::ProductMeta m;
  m.date = "2023-11-20";
  m.calibration_version = 1;
  m.generation_date = "2023-11-21T00:00:00.000Z";
  m.input_files = nlohmann::json::array();
  m.scalar = in.scalar;
  m.segments = in.segments;
  m.selection_name = "night";
  m.selection = in.selection;
  const std::string out = (dir / products::product_file_name("FGM_LR_1B", m.date, products::kProcessingBaseline, 1, "cdf")).string();
  a = std::chrono::steady_clock::now();
  products::write_product_cdf(out, c, m);
  const double t_write = seconds_since(a);
  std::printf(
      "product CDF, one day at %g Hz: %zu rows, %.1f MB; read telemetry %.3f s, rows and flags %.3f s, write %.3f s "
      "(fsync included): %.3f s in all; peak memory %ld MB\n",
      rate, c.n, static_cast<double>(fs::file_size(out)) / 1e6, t_load, t_rows, t_write, t_load + t_rows + t_write,
      peak_rss_mb());
  fs::remove_all(dir);
}

}  // namespace

int main(int argc, char** argv) {
  bench(1.0);
  if (!(argc > 1 && std::strcmp(argv[1], "--no-50hz") == 0)) bench(50.0);
  return 0;
}
