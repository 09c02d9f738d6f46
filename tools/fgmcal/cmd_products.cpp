// `fgmcal products`: the daily products of the stored history, in batch
// (reprocessing), outside the running pipeline (the same library as the
// products service: fgmcal::products).
#include <cstdio>
#include <filesystem>
#include <memory>

#include "commands.hpp"
#include "progress.hpp"
#include "fgmcal/config/config.hpp"
#include "fgmcal/products/writer.hpp"

namespace fgmcal::cli {
namespace {

struct ProductsArgs {
  std::string config, db, out, from, to, format;
  bool quiet = false, record = false;
};

int run_products(const ProductsArgs& a) {
  config::Config c;
  if (!a.config.empty()) {
    c = config::Config::read(a.config);
  } else {
    if (a.db.empty()) throw std::runtime_error("fgmcal products: give --db (or --config)");
    store::Store s(a.db, store::Store::Mode::read_only);
    const auto stored = s.cursor("pipeline", "config");
    if (!stored)
      throw std::runtime_error(a.db + ": no pipeline configuration stored (no service has run on it); give --config");
    c = config::Config::from_json(nlohmann::json::parse(*stored));
  }
  if (!a.db.empty()) c.paths.database = a.db;
  if (!a.out.empty()) c.paths.products = a.out;
  if (!a.format.empty()) c.products.format = a.format;
  c.validate();
  // --out without --record is an export: the files are written there, the store's records and
  // the pipeline's products are left alone. Without --out, or with --record, the folder written
  // is the canonical one and the store records it.
  const bool exporting = !a.out.empty() && !a.record;
  if (a.record && a.out.empty()) throw std::runtime_error("fgmcal products: --record needs --out (the folder to make canonical)");
  store::Store s(c.paths.database, exporting ? store::Store::Mode::read_only : store::Store::Mode::read_write);
  products::Writer w(c);
  w.set_export(exporting);
  std::vector<products::DueDay> due = w.plan(s, a.from, a.to, exporting);
  std::vector<std::string> not_produced;  // export: days whose current inputs the pipeline has not produced yet
  if (exporting) {
    std::erase_if(due, [&](const products::DueDay& d) {
      if (d.calibration_version != 0) return false;
      not_produced.push_back(d.date);
      return true;
    });
  }
  // The table after the bar (one line a day written), so that the two do not interleave on a terminal.
  ProgressBar bar("products", "days", a.quiet);
  std::vector<std::string> lines;
  for (const auto& d : due) {
    const store::ProductRecord p = w.write(s, d);
    const auto& n = w.last_counts();
    char line[512];
    std::snprintf(line, sizeof line, "%-10s  %8ld  %7ld  %9zu  %12zu  %s\n", p.date.c_str(), p.rows, p.calibration_version,
                  n.at("no_attitude"), n.at("not_quiet"), std::filesystem::path(p.path).filename().c_str());
    lines.emplace_back(line);
    bar.update(lines.size(), due.size(), p.date);
  }
  bar.finish();
  std::printf("%-10s  %8s  %7s  %-9s  %-12s  %s\n", "date", "rows", "version", "no att.", "not quiet", "file");
  for (const auto& l : lines) std::fputs(l.c_str(), stdout);
  const std::size_t recorded = s.products(a.from, a.to, false).size();
  std::size_t complete = 0;
  for (const auto& d : s.ingest_days(a.from, a.to, false)) complete += d.complete ? 1 : 0;
  if (exporting) {
    std::printf("%zu products exported to %s (the pipeline's records and products unchanged)\n", due.size(),
                c.paths.products.c_str());
    if (!not_produced.empty())
      std::printf("%zu days not exported: their current inputs have no product from the pipeline yet (first %s)\n",
                  not_produced.size(), not_produced.front().c_str());
  } else {
    std::printf("%zu products written to %s and recorded; %zu other days up to date; %zu complete days without a product "
                "(no usable calibration yet)\n",
                due.size(), c.paths.products.c_str(), recorded - std::min(recorded, due.size()),
                complete - std::min(complete, recorded));
  }
  return 0;
}

}  // namespace

void register_products(CLI::App& app) {
  auto a = std::make_shared<ProductsArgs>();
  CLI::App* sub = app.add_subcommand(
      "products", "Write the daily products (ICD 7) of the stored history that are missing or out of date");
  sub->add_option("--db", a->db, "Pipeline database (the configuration stored in it names the archive, models, indices)");
  sub->add_option("--out", a->out, "Export the products into this folder, the store's records unchanged");
  sub->add_flag("--record", a->record, "With --out: make that folder the canonical one (the store records its files)");
  sub->add_option("--config", a->config, "Pipeline configuration (JSON) instead of the one stored in the database")
      ->check(CLI::ExistingFile);
  sub->add_option("--from", a->from, "First UTC day (YYYY-MM-DD)");
  sub->add_option("--to", a->to, "Day after the last (YYYY-MM-DD, exclusive)");
  sub->add_option("--format", a->format, "cdf (ICD 7) or csv (default: the configuration's products.format)")
      ->check(CLI::IsMember({"cdf", "csv"}));
  sub->add_flag("--quiet", a->quiet, "No progress bar or progress log lines");
  sub->footer("Example: build/bin/fgmcal products --db build/demo/work/fgmcal.db --out /tmp/products --from 2023-11-20");
  sub->callback([a] {
    if (const int rc = run_products(*a); rc != 0) throw CLI::RuntimeError(rc);
  });
}

}  // namespace fgmcal::cli
