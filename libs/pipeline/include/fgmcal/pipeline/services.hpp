// The four pipeline services as library classes (each `main` only builds one
// from the configuration and runs it).
//
// Design: the SQLite store is the source of truth and the bus carries
// triggers. Each service, on a message or on its poll timer, compares what
// the store says is available with what it has produced, and does the
// missing work — so a service that was down, or a message dropped by
// PUB/SUB, costs latency, never data, and a restart repeats nothing that was
// committed.
//  * ingest: reads new bytes of the spool files (offsets in the store),
//    validates them (ICD §3 reader), appends accepted packets to the daily
//    archive (fsync before the offset moves), publishes them, and records
//    per-day counts; a day is complete when data `day_grace_s` into the next
//    day has arrived, or when the spool has been idle for `idle_complete_s`.
//  * scalar: calibrates every complete day that has no result, or whose data
//    changed after its result.
//  * euler: estimates every segment whose days all have scalar results, when
//    it has none or an older one than its days' latest.
//  * products: writes the calibrated daily product for every day with a
//    scalar result and an Euler segment, when it is missing or older.
#pragma once

#include <atomic>
#include <memory>
#include <string>

#include "fgmcal/config/config.hpp"

namespace fgmcal::pipeline {

/// Set by SIGTERM/SIGINT: finish the current unit of work, commit, exit 0.
std::atomic<bool>& stop_requested();
void install_signal_handlers();

class Service {
 public:
  virtual ~Service() = default;
  /// Runs until stop_requested(); returns the process exit code.
  virtual int run() = 0;
};

std::unique_ptr<Service> make_ingest(const config::Config& c);
std::unique_ptr<Service> make_scalar(const config::Config& c);
std::unique_ptr<Service> make_euler(const config::Config& c);
std::unique_ptr<Service> make_products(const config::Config& c);

/// Entry point shared by the four mains: `<name> --config FILE`.
int service_main(int argc, char** argv, const char* name, std::unique_ptr<Service> (*make)(const config::Config&));

}  // namespace fgmcal::pipeline
