// `fgmcal invert`: the joint estimation of the FGM Euler angles and a field
// model from MSS-1 and Swarm data (section 3.2 of the source paper).
#include <cstdio>
#include <filesystem>
#include <memory>

#include "commands.hpp"
#include "progress.hpp"
#include "fgmcal/invert/run.hpp"
#include "fgmcal/store/store.hpp"

namespace fgmcal::cli {
namespace {

struct InvertArgs {
  std::string config, root, db;
  bool json = false, quiet = false;
};

void run_invert(const InvertArgs& a) {
  namespace fs = std::filesystem;
  invert::InversionConfig c = invert::InversionConfig::read(a.config);
  const fs::path root = a.root.empty() ? fs::current_path() : fs::path(a.root);
  auto data = [&](const std::string& p) { return fs::path(p).is_absolute() ? p : (root / p).string(); };
  // Model files: a path (absolute, or relative to the root), else a bare name in the model folder.
  auto model = [&](const std::string& p) { return fs::exists(data(p)) ? data(p) : resolve_model(p); };
  c.rewrite_paths(data, model);
  ProgressBar bar("invert", "iterations", a.quiet);
  c.solver.progress = bar.callback();
  const invert::Report r = invert::run(c);
  bar.finish();
  if (!a.db.empty()) {
    store::Store s(a.db);
    store::InversionRecord rec;
    rec.name = c.name;
    rec.period_start = c.start;
    rec.period_end = c.end;
    rec.euler_deg = r.euler_deg;
    rec.sigma_arcsec = r.sigma_arcsec;
    rec.converged = r.converged;
    rec.iterations = r.iterations;
    rec.n_values = static_cast<long>(r.n_values);
    rec.shc_file = r.shc_file.value_or("");
    rec.report = invert::to_json(r);
    rec.software_version = kSoftware;
    s.put_inversion(rec);
  }
  for (const auto& w : r.warnings) std::fprintf(stderr, "fgmcal: warning: %s\n", w.c_str());
  if (a.json) {
    std::printf("%s\n", invert::to_json(r).dump(1).c_str());
  } else {
    char head[160];
    std::snprintf(head, sizeof head, ": %s after %d iterations; %zu values, %d parameters, condition %.3g; data %s to %s",
                  r.converged ? "converged" : "NOT converged", r.iterations, r.n_values, r.n_parameters, r.condition,
                  r.data_first.c_str(), r.data_last.c_str());
    std::fputs(wrap(c.name + head, 0, 4).c_str(), stdout);
    std::printf("Euler angles (3-2-3, ASC → FGM): alpha %.6f  beta %.6f  gamma %.6f deg\n", r.euler_deg[0], r.euler_deg[1],
                r.euler_deg[2]);
    std::printf("                          sigma: %.2f  %.2f  %.2f arcsec\n", r.sigma_arcsec[0], r.sigma_arcsec[1],
                r.sigma_arcsec[2]);
    std::printf("%-8s %-8s %8s %9s %9s\n", "data", "comp.", "N", "mean nT", "rms nT");
    for (const auto& [sat, comps] : r.misfit)
      for (const auto& [comp, acc] : comps) {
        const auto st = acc.summary();
        std::printf("%-8s %-8s %8zu %9.3f %9.3f\n", sat.c_str(), comp.c_str(), st.n, st.mean, st.rms);
      }
    std::fputs(wrap(std::string("model: ") + (r.shc_file ? *r.shc_file : std::string("none written (the fit did not converge)")), 0, 4).c_str(),
               stdout);
  }
  if (!r.converged) throw std::runtime_error(c.name + ": the fit did not converge; no model written (see the warnings)");
}

}  // namespace

void register_invert(CLI::App& app) {
  auto a = std::make_shared<InvertArgs>();
  CLI::App* sub = app.add_subcommand("invert", "Joint estimation of the Euler angles and a field model (MSS-1 + Swarm)");
  sub->footer("Example: build/bin/fgmcal invert --config config/invert/24a.json --root build/demo");
  sub->add_option("--config", a->config, "Inversion configuration (JSON)")->required()->check(CLI::ExistingFile);
  sub->add_option("--root", a->root, "Folder that relative data paths of the configuration start from (default: the current one)");
  sub->add_flag("--json", a->json, "Print the full report as JSON");
  sub->add_option("--db", a->db, "Also store the result in this pipeline database (fgmcal history inversions)");
  sub->add_flag("--quiet", a->quiet, "No progress bar or progress log lines");
  sub->callback([a] { run_invert(*a); });
}

}  // namespace fgmcal::cli
