// `fgmcal simulate` (a whole mission with its truth) and `fgmcal inspect`
// (what a telemetry stream holds and what is wrong with it).
#include <unistd.h>

#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "fgmcal/core/time.hpp"
#include "progress.hpp"
#include "fgmcal/sim/simulator.hpp"
#include "fgmcal/telemetry/reader.hpp"

namespace fgmcal::cli {
namespace {

struct SimulateArgs {
  std::string start, out, scenario;
  int days = 1;
  std::uint64_t seed = 1;
  double rate = 1.0;
  bool quiet = false;
};

void run_simulate(const SimulateArgs& a) {
  sim::SimulationRequest r;
  r.start_date = a.start;
  r.days = a.days;
  r.out_dir = a.out;
  r.seed = a.seed;
  r.rate_hz = a.rate;
  r.model_dir = model_dir();
  if (!a.scenario.empty()) r.scenario = sim::Scenario::read(a.scenario);
  ProgressBar bar("simulate", "days", a.quiet);
  const auto progress = [&](int done, int total) {
    const std::string day =
        time::TaiTime::from_mjd2000_utc(time::TaiTime::parse_iso_utc(a.start).mjd2000_utc() + done - 1).iso_utc(0).substr(0, 10);
    bar.update(static_cast<std::size_t>(done), static_cast<std::size_t>(total), day);
  };
  const sim::SimulationSummary s = sim::simulate(r, progress);
  bar.finish();
  std::printf("simulated %d day(s) from %s: %llu packets (%.1f MB),\n  %llu faults injected, %llu Swarm records\n",
              s.days, a.start.c_str(), static_cast<unsigned long long>(s.packets), s.bytes / 1e6,
              static_cast<unsigned long long>(s.faults), static_cast<unsigned long long>(s.swarm_records));
  std::printf("written: %s/{telemetry/,indices/,swarm/,preflight.json,scenario.json,truth.json}\n", a.out.c_str());
}

struct InspectArgs {
  std::vector<std::string> files;
  bool json = false;
  double window_s = 5.0;
  std::string mission_start, mission_end;
  double max_jump_s = telemetry::ReaderOptions{}.max_time_jump_s;
};

void run_inspect(const InspectArgs& a) {
  telemetry::ReaderOptions o;
  o.reorder_window_s = a.window_s;
  o.max_time_jump_s = a.max_jump_s;
  if (!a.mission_start.empty()) o.mission_start_tai = time::TaiTime::parse_iso_utc(a.mission_start).seconds_since_1958();
  if (!a.mission_end.empty()) o.mission_end_tai = time::TaiTime::parse_iso_utc(a.mission_end).seconds_since_1958();
  telemetry::PacketReader reader(o);
  telemetry::read_paths(a.files, reader);
  const telemetry::ReaderStats& s = reader.stats();
  auto utc = [](const std::optional<time::TaiTime>& t) { return t ? t->iso_utc(3) : std::string(); };
  if (a.json) {
    nlohmann::json j;
    for (telemetry::Apid id : telemetry::kAllApids) {
      const auto& x = s.of(id);
      j["apids"][std::string(telemetry::apid_name(id))] = {
          {"valid", x.valid},     {"first_utc", utc(x.first)},           {"last_utc", utc(x.last)},
          {"gaps", x.gaps},       {"missing_packets", x.missing_packets}, {"duplicates", x.duplicates},
          {"late", x.late},       {"status_invalid", x.status_invalid}, {"conflicts", x.conflicts}};
    }
    j["rejected"] = nlohmann::json::object();
    for (const auto& [why, n] : s.rejected.by_reason()) j["rejected"][why] = n;
    j["skipped_octets"] = s.rejected.skipped_octets;
    j["bytes"] = s.bytes;
    std::printf("%s\n", j.dump(1).c_str());
    return;
  }
  std::printf("%-5s %10s  %-24s %-24s %6s %8s %6s %6s %5s\n", "APID", "valid", "first (UTC)", "last (UTC)", "gaps",
              "missing", "dups", "confl", "late");
  for (telemetry::Apid id : telemetry::kAllApids) {
    const auto& x = s.of(id);
    std::printf("%-5s %10llu  %-24s %-24s %6llu %8llu %6llu %6llu %5llu\n", std::string(telemetry::apid_name(id)).c_str(),
                static_cast<unsigned long long>(x.valid), utc(x.first).c_str(), utc(x.last).c_str(),
                static_cast<unsigned long long>(x.gaps), static_cast<unsigned long long>(x.missing_packets),
                static_cast<unsigned long long>(x.duplicates), static_cast<unsigned long long>(x.conflicts),
                static_cast<unsigned long long>(x.late));
  }
  std::string rejected;
  for (const auto& [why, n] : s.rejected.by_reason())
    rejected += (rejected.empty() ? "" : ", ") + std::string(why) + " " + std::to_string(n);
  std::printf("rejected: %s; %llu octets skipped of %llu\n", rejected.c_str(),
              static_cast<unsigned long long>(s.rejected.skipped_octets), static_cast<unsigned long long>(s.bytes));
}

}  // namespace

void register_simulate(CLI::App& app) {
  auto a = std::make_shared<SimulateArgs>();
  CLI::App* sub = app.add_subcommand("simulate", "Simulate an MSS-1A mission in the ICD formats, with its truth");
  sub->footer("Example: build/bin/fgmcal simulate --start 2023-11-20 --days 2 --out /tmp/sim");
  sub->add_option("--start", a->start, "First UTC day, YYYY-MM-DD")->required();
  sub->add_option("--days", a->days, "Number of days")->required()->check(CLI::PositiveNumber);
  sub->add_option("--out", a->out, "Output folder")->required();
  sub->add_option("--seed", a->seed, "Random seed")->capture_default_str();
  sub->add_option("--rate", a->rate, "FGM rate [Hz] (other APIDs at min(rate, 1 Hz))")->capture_default_str();
  sub->add_option("--scenario", a->scenario, "Scenario JSON overriding the defaults");
  sub->add_flag("--quiet", a->quiet, "No progress bar or progress log lines");
  sub->callback([a] { run_simulate(*a); });
}

void register_inspect(CLI::App& app) {
  auto a = std::make_shared<InspectArgs>();
  CLI::App* sub = app.add_subcommand("inspect", "Report what telemetry files hold: packets per APID, gaps, rejects");
  sub->footer("Example: build/bin/fgmcal inspect build/demo/telemetry");
  sub->add_option("files", a->files, "Packet files or folders")->required();
  sub->add_flag("--json", a->json, "JSON output");
  sub->add_option("--reorder-window-s", a->window_s, "Re-ordering window [s]")->capture_default_str()->check(CLI::Range(0.0, 3600.0));
  sub->add_option("--mission-start", a->mission_start, "Packets dated before this UTC day are rejected as 'time'");
  sub->add_option("--mission-end", a->mission_end, "Packets dated from this UTC day on are rejected as 'time'");
  sub->add_option("--max-time-jump-s", a->max_jump_s, "Packets this far from the stream's recent time are rejected as 'time'")
      ->capture_default_str();
  sub->callback([a] { run_inspect(*a); });
}

}  // namespace fgmcal::cli
