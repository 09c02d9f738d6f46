// Subcommands of the `fgmcal` tool. Each registers itself on the CLI11 app
// and runs when selected; errors are reported as exceptions with a message
// that names the file, line or argument at fault.
#pragma once

#include <CLI/CLI.hpp>
#include <memory>
#include <string>
#include <vector>

#include "fgmcal/geomag/io.hpp"
#include "fgmcal/version.hpp"

namespace fgmcal::cli {

void register_field(CLI::App& app);
void register_spectrum(CLI::App& app);
void register_orbit_field(CLI::App& app);
void register_simulate(CLI::App& app);
void register_inspect(CLI::App& app);
void register_calibrate_scalar(CLI::App& app);
void register_estimate_euler(CLI::App& app);
void register_history(CLI::App& app);  ///< history, trend, periodogram
void register_pipeline(CLI::App& app);
void register_replay(CLI::App& app);
void register_invert(CLI::App& app);
void register_products(CLI::App& app);
void register_keygen(CLI::App& app);
void register_verdict(CLI::App& app);
void register_report(CLI::App& app);
void register_store(CLI::App& app);  ///< store rebuild

using geomag::model_dir;
using geomag::resolve_model;
std::vector<std::string> split_commas(const std::string& s);
/// `text` broken at spaces into lines of at most `width` columns, the first starting at
/// column `first` and the others indented to `indent`; newline-terminated.
std::string wrap(const std::string& text, std::size_t first, std::size_t indent, std::size_t width = 100);
/// CLI11's help in at most 100 columns: descriptions wrapped beside their column, footers
/// (examples) broken at spaces with a shell continuation. Set on the app before its subcommands.
std::shared_ptr<CLI::Formatter> narrow_formatter();

/// A path as a person reads it: relative to the current folder when it lies under it, else absolute.
std::string near(const std::string& path);

}  // namespace fgmcal::cli
