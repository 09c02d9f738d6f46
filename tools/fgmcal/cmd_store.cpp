// `fgmcal store rebuild`: the ingest history made again from the archive after the database
// was lost (see fgmcal/pipeline/rebuild.hpp).
#include <cstdio>
#include <filesystem>
#include <memory>

#include "commands.hpp"
#include "fgmcal/config/config.hpp"
#include "fgmcal/core/json.hpp"
#include "fgmcal/pipeline/rebuild.hpp"
#include "fgmcal/store/store.hpp"

namespace fgmcal::cli {
namespace {

struct StoreArgs {
  std::string config, db;
  bool force = false;
};

// The configuration: the file given, or the one the services stored in the database.
config::Config configuration(const StoreArgs& a) {
  if (!a.config.empty()) {
    config::Config c = config::Config::read(a.config);
    if (!a.db.empty()) c.paths.database = a.db;
    return c;
  }
  if (a.db.empty()) throw std::runtime_error("fgmcal store rebuild: give --config (or --db of a database that has one)");
  std::error_code ec;
  if (!std::filesystem::exists(a.db, ec) || std::filesystem::file_size(a.db, ec) == 0)
    throw std::runtime_error(a.db + ": missing or empty, so it holds no configuration: give --config, the pipeline's");
  std::optional<std::string> stored;
  {
    store::Store s(a.db, store::Store::Mode::read_only);
    stored = s.cursor("pipeline", "config");
  }
  if (!stored) throw std::runtime_error(a.db + ": no pipeline configuration stored in it; give --config");
  config::Config c = config::Config::from_json(json_strict::parse(*stored));
  c.paths.database = a.db;
  return c;
}

}  // namespace

void register_store(CLI::App& app) {
  auto a = std::make_shared<StoreArgs>();
  CLI::App* store = app.add_subcommand("store", "Maintenance of the pipeline's database");
  store->require_subcommand(1);
  store->footer("Example: build/bin/fgmcal store rebuild --config config/mss1a.json");
  CLI::App* sub = store->add_subcommand(
      "rebuild", "Rebuild the ingest history (days, counts, archive sizes, cursors) from the archive, the services stopped");
  sub->add_option("--config", a->config, "Pipeline configuration (JSON): names the database, archive and spool");
  sub->add_option("--db", a->db, "Database to rebuild (default: the configuration's paths.database)");
  sub->add_flag("--force", a->force, "Replace an ingest history the database already has");
  sub->footer(wrap("Counts of duplicates, conflicts and rejects before the rebuild were in the lost database and start "
                   "again from zero.",
                   0, 0) +
              "Example: build/bin/fgmcal store rebuild --config config/mss1a.json");
  sub->callback([a] {
    const config::Config c = configuration(*a);
    const auto r = pipeline::rebuild_ingest_history(c, a->force);
    std::printf("%s: ingest history rebuilt from %s: %zu days (%zu complete), %llu packets, %llu octets\n",
                c.paths.database.c_str(), c.paths.archive.c_str(), r.days, r.complete_days,
                static_cast<unsigned long long>(r.packets), static_cast<unsigned long long>(r.octets));
    std::printf("spool: %zu files wholly archived (marked read), %zu to be read again from their start\n",
                r.spool_files_read, r.spool_files_reread);
  });
}

}  // namespace fgmcal::cli
