// Subcommands of the `fgmcal` tool. Each registers itself on the CLI11 app
// and runs when selected; errors are reported as exceptions with a message
// that names the file, line or argument at fault.
#pragma once

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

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

/// Version string stored with every result.
inline constexpr const char* kSoftwareVersion = "fgmcal 0.1.0";

/// Folder of the shipped model files: $FGMCAL_DATA_DIR/models, else the
/// source tree's config/models, else the installed share/fgmcal/models.
std::string model_dir();
/// A model argument: a path, or the bare name of a file in model_dir().
std::string resolve_model(const std::string& name_or_path);
std::vector<std::string> split_commas(const std::string& s);

}  // namespace fgmcal::cli
