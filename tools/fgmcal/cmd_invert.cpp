// `fgmcal invert`: the joint estimation of the FGM Euler angles and a field
// model from MSS-1 and Swarm data (section 3.2 of the source paper).
#include <cstdio>
#include <filesystem>
#include <memory>

#include "commands.hpp"
#include "fgmcal/invert/run.hpp"
#include "fgmcal/store/store.hpp"

namespace fgmcal::cli {
namespace {

struct InvertArgs {
  std::string config, root, db;
  bool json = false;
};

void run_invert(const InvertArgs& a) {
  namespace fs = std::filesystem;
  invert::InversionConfig c = invert::InversionConfig::read(a.config);
  const fs::path root = a.root.empty() ? fs::current_path() : fs::path(a.root);
  auto data = [&](const std::string& p) { return fs::path(p).is_absolute() ? p : (root / p).string(); };
  // Model files: a path (absolute, or relative to the root), else a bare name in the model folder.
  auto model = [&](const std::string& p) { return fs::exists(data(p)) ? data(p) : resolve_model(p); };
  c.rewrite_paths(data, model);
  const nlohmann::json j = invert::run(c);
  if (!a.db.empty()) {
    store::Store s(a.db);
    store::InversionRecord r;
    r.name = c.name;
    r.period_start = c.start;
    r.period_end = c.end;
    r.euler_deg = j["euler_deg"].get<std::array<double, 3>>();
    r.sigma_arcsec = j["sigma_arcsec"].get<std::array<double, 3>>();
    r.converged = j["converged"].get<bool>();
    r.iterations = j["iterations"].get<long>();
    r.n_values = j["n_data"]["values"].get<long>();
    r.shc_file = j["shc_file"].get<std::string>();
    r.report = j;
    r.software_version = kSoftwareVersion;
    s.put_inversion(r);
  }
  for (const auto& w : j["warnings"]) std::fprintf(stderr, "fgmcal: warning: %s\n", w.get<std::string>().c_str());
  if (a.json) {
    std::printf("%s\n", j.dump(1).c_str());
    return;
  }
  std::printf("%s: %s after %d iterations; %zu values, %zu parameters, condition %.3g\n", c.name.c_str(),
              j["converged"].get<bool>() ? "converged" : "NOT converged", j["iterations"].get<int>(),
              j["n_data"]["values"].get<std::size_t>(), j["n_data"]["parameters"].get<std::size_t>(),
              j["condition_number"].get<double>());
  std::printf("Euler angles (3-2-3, ASC → FGM): alpha %.6f  beta %.6f  gamma %.6f deg\n", j["euler_deg"][0].get<double>(),
              j["euler_deg"][1].get<double>(), j["euler_deg"][2].get<double>());
  std::printf("                          sigma: %.2f  %.2f  %.2f arcsec\n", j["sigma_arcsec"][0].get<double>(),
              j["sigma_arcsec"][1].get<double>(), j["sigma_arcsec"][2].get<double>());
  std::printf("%-8s %-8s %8s %9s %9s\n", "data", "comp.", "N", "mean nT", "rms nT");
  for (const auto& [sat, comps] : j["misfit"].items())
    for (const auto& [comp, st] : comps.items())
      std::printf("%-8s %-8s %8zu %9.3f %9.3f\n", sat.c_str(), comp.c_str(), st["n"].get<std::size_t>(),
                  st["mean"].get<double>(), st["rms"].get<double>());
  std::printf("model: %s\n", j["shc_file"].get<std::string>().c_str());
}

}  // namespace

void register_invert(CLI::App& app) {
  auto a = std::make_shared<InvertArgs>();
  CLI::App* sub = app.add_subcommand("invert", "Joint estimation of the Euler angles and a field model (MSS-1 + Swarm)");
  sub->add_option("--config", a->config, "Inversion configuration (JSON)")->required()->check(CLI::ExistingFile);
  sub->add_option("--root", a->root, "Folder that relative data paths of the configuration start from (default: the current one)");
  sub->add_flag("--json", a->json, "Print the full report as JSON");
  sub->add_option("--db", a->db, "Also store the result in this pipeline database (fgmcal history inversions)");
  sub->callback([a] { run_invert(*a); });
}

}  // namespace fgmcal::cli
