// `fgmcal keygen DIR`: a CURVE key pair for the authenticated bus.
#include <cstdio>
#include <memory>

#include "commands.hpp"
#include "fgmcal/bus/curve.hpp"

namespace fgmcal::cli {

void register_keygen(CLI::App& app) {
  auto dir = std::make_shared<std::string>();
  auto name = std::make_shared<std::string>("fgmcal");
  auto force = std::make_shared<bool>(false);
  CLI::App* sub = app.add_subcommand("keygen", "Write a CURVE key pair (NAME.key public, NAME.key_secret private) into DIR");
  sub->add_option("dir", *dir, "Folder of the key files")->required();
  sub->add_option("--name", *name, "Name of the key pair (a host or a peer)")->capture_default_str();
  sub->add_flag("--force", *force, "Replace an existing key pair of that name");
  sub->footer("Example: build/bin/fgmcal keygen build/demo/keys --name ground-station");
  sub->callback([dir, name, force] {
    const auto [pub, sec] = bus::write_key_pair(*dir, *name, bus::generate_key_pair(), *force);
    std::printf("public key: %s\nkey pair (keep secret, mode 0600): %s\n", pub.c_str(), sec.c_str());
  });
}

}  // namespace fgmcal::cli
