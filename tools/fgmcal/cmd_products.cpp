// `fgmcal products`: the daily calibrated products of the days that are due,
// from the pipeline database and archive, outside the running pipeline (the
// same writer as the products service: fgmcal::products).
#include <cstdio>
#include <memory>

#include "commands.hpp"
#include "fgmcal/config/config.hpp"
#include "fgmcal/products/writer.hpp"

namespace fgmcal::cli {
namespace {

struct ProductsArgs {
  std::string config, from, to;
};

void run_products(const ProductsArgs& a) {
  const config::Config c = config::Config::read(a.config);
  store::Store s(c.paths.database);
  const products::Writer w(c);
  const auto due = w.plan(s, a.from, a.to);
  std::printf("%-10s  %8s  %7s  %s\n", "date", "samples", "version", "file");
  for (const auto& d : due) {
    const store::ProductRecord p = w.write(s, d);
    std::printf("%-10s  %8ld  %7ld  %s\n", p.date.c_str(), p.rows, p.calibration_version, p.path.c_str());
  }
  std::printf("%zu products written; the other days are up to date or have no usable calibration\n", due.size());
}

}  // namespace

void register_products(CLI::App& app) {
  auto a = std::make_shared<ProductsArgs>();
  CLI::App* sub = app.add_subcommand("products", "Write the daily calibrated products that are due (missing or out of date)");
  sub->add_option("--config", a->config, "Pipeline configuration (JSON): database, archive and product folders")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("--from", a->from, "First UTC day (YYYY-MM-DD)");
  sub->add_option("--to", a->to, "Day after the last (YYYY-MM-DD, exclusive)");
  sub->footer("Example: fgmcal products --config build/demo/work/config.json");
  sub->callback([a] { run_products(*a); });
}

}  // namespace fgmcal::cli
