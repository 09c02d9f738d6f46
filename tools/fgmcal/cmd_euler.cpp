// `fgmcal estimate-euler`: Euler angles FGM ← star tracker per segment
// against a reference model, with selection, validation and periodicity.
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "fgmcal/euler/run.hpp"

namespace fgmcal::cli {
namespace {

struct EulerArgs {
  std::vector<std::string> telemetry;
  std::string preflight, indices, scalar, from, to;
  std::string models = "CHAOS-7.18_core.shc,CHAOS-7_static.shc";
  int nmax = 60;
  double segment_days = 1.0;
  std::string select = "night", external = "none";
  bool json = false;
};

void run_euler(const EulerArgs& a) {
  const auxdata::Preflight pre = auxdata::Preflight::read(a.preflight);
  auxdata::GeomagneticIndices idx;
  for (const auto& r : idx.add_folder(a.indices)) {
    for (const auto& p : r.problems) std::fprintf(stderr, "fgmcal: warning: %s\n", p.c_str());
  }
  std::vector<std::string> paths;
  for (const auto& m : split_commas(a.models)) paths.push_back(resolve_model(m));
  const geomag::FieldModel model = geomag::FieldModel::load(paths);
  dataset::LoadOptions lo;
  if (!a.from.empty()) lo.from_mjd2000 = time::TaiTime::parse_iso_utc(a.from).mjd2000_utc();
  if (!a.to.empty()) lo.to_mjd2000 = time::TaiTime::parse_iso_utc(a.to).mjd2000_utc();
  const dataset::Dataset d = dataset::load(a.telemetry, lo);
  euler::ScalarByDay scalar;
  if (!a.scalar.empty()) {
    std::ifstream in(a.scalar);
    if (!in) throw std::runtime_error(a.scalar + ": cannot open scalar calibration file");
    scalar = euler::scalar_by_day(nlohmann::json::parse(in));
  } else {
    scalar = euler::scalar_by_day(calib::calibrate_days(d, pre, {}, lo.from_mjd2000, lo.to_mjd2000));
  }
  euler::RunOptions o;
  o.segment_days = a.segment_days;
  o.selection = euler::Selection::preset(a.select);
  o.selection_name = a.select;
  if (a.external != "none" && a.external != "dst") throw std::invalid_argument("--external must be none or dst");
  o.euler.external_dst = a.external == "dst";
  o.geometry.model_nmax = a.nmax;
  o.from_mjd2000 = lo.from_mjd2000;
  o.to_mjd2000 = lo.to_mjd2000;
  const nlohmann::json j = euler::run(d, scalar, pre, model, idx, o);
  if (a.json) {
    std::printf("%s\n", j.dump(1).c_str());
    return;
  }
  std::printf("%-20s %-20s %7s %7s %13s %13s %13s %8s %8s %8s %6s\n", "start (UTC)", "end", "used", "rej", "alpha [deg]",
              "beta [deg]", "gamma [deg]", "sa [\"]", "sb [\"]", "sg [\"]", "MLT");
  for (const auto& s : j["segments"]) {
    const bool ok = s["usable"].get<bool>();
    std::printf("%-20s %-20s %7zu %7zu %13.7f %13.7f %13.7f %8.2f %8.2f %8.2f %6.2f%s\n",
                s["start_utc"].get<std::string>().c_str(), s["end_utc"].get<std::string>().c_str(),
                s["n_used"].get<std::size_t>(), s["n_rejected"].get<std::size_t>(), s["euler_deg"][0].get<double>(),
                s["euler_deg"][1].get<double>(), s["euler_deg"][2].get<double>(), s["sigma_arcsec"][0].get<double>(),
                s["sigma_arcsec"][1].get<double>(), s["sigma_arcsec"][2].get<double>(),
                s["ascending_node_mlt_h"].is_null() ? 0.0 : s["ascending_node_mlt_h"].get<double>(),
                ok ? "" : ("  " + s.value("reason", std::string())).c_str());
  }
  std::printf("mean: %.7f %.7f %.7f deg, scatter %.2f %.2f %.2f arcsec\n", j["mean_euler_deg"][0].get<double>(),
              j["mean_euler_deg"][1].get<double>(), j["mean_euler_deg"][2].get<double>(), j["scatter_arcsec"][0].get<double>(),
              j["scatter_arcsec"][1].get<double>(), j["scatter_arcsec"][2].get<double>());
  for (const char* c : {"N", "E", "C", "F"}) {
    const auto& m = j["residuals"]["model"][c];
    std::printf("residual vs model %s: n %zu, mean %.3f, std %.3f, rms %.3f nT\n", c, m["n"].get<std::size_t>(),
                m["mean"].get<double>(), m["std"].get<double>(), m["rms"].get<double>());
  }
}

}  // namespace

void register_estimate_euler(CLI::App& app) {
  auto a = std::make_shared<EulerArgs>();
  CLI::App* sub = app.add_subcommand("estimate-euler", "Euler angles FGM ← star tracker against a reference model");
  sub->add_option("--telemetry", a->telemetry, "Packet files or folders")->required();
  sub->add_option("--preflight", a->preflight, "Pre-flight calibration file")->required();
  sub->add_option("--indices", a->indices, "Folder of Kp, Dst and OMNI2 files")->required();
  sub->add_option("--model", a->models, "Reference model files, comma-separated")->capture_default_str();
  sub->add_option("--nmax", a->nmax, "Highest degree of the reference model")->capture_default_str();
  sub->add_option("--segment-days", a->segment_days, "Segment length [days]")->capture_default_str();
  sub->add_option("--select", a->select, "Data selection: paper, night or none")->capture_default_str();
  sub->add_option("--external", a->external, "External field co-estimated: none or dst")->capture_default_str();
  sub->add_option("--scalar", a->scalar, "JSON of fgmcal calibrate-scalar (else it is run first)");
  sub->add_option("--from", a->from, "First UTC day");
  sub->add_option("--to", a->to, "Day after the last");
  sub->add_flag("--json", a->json, "JSON output");
  sub->callback([a] { run_euler(*a); });
}

}  // namespace fgmcal::cli
