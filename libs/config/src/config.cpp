// The pipeline configuration: strict reading, validation, resolution of
// relative paths and the configuration hash (see config.hpp).
#include "fgmcal/config/config.hpp"

#include "fgmcal/core/endpoint.hpp"
#include "fgmcal/core/json.hpp"

#include <charconv>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>

namespace fgmcal::config {
namespace {

using nlohmann::json;

const json& sub(const json& j, const char* key) { return Section::sub(j, key); }

bool date_ok(const std::string& d) {
  if (d.size() != 10 || d[4] != '-' || d[7] != '-') return false;
  for (int i : {0, 1, 2, 3, 5, 6, 8, 9})
    if (d[i] < '0' || d[i] > '9') return false;
  const int m = std::stoi(d.substr(5, 2)), day = std::stoi(d.substr(8, 2));
  return m >= 1 && m <= 12 && day >= 1 && day <= 31;
}

std::string fmt_number(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

}  // namespace

Config Config::from_json(const json& j) {
  if (!j.is_object()) throw ConfigError("configuration must be a JSON object");
  Config c;
  Section top(j, "");
  std::string mission = c.mission;
  json dummy;
  top("mission", mission);
  for (const char* s : {"paths", "endpoints", "ingest", "scalar", "euler", "calibration", "products", "security", "web",
                        "logging"})
    top(s, dummy);
  top.done();
  c.mission = mission;
  {
    Section s(sub(j, "paths"), "paths.");
    auto& p = c.paths;
    s("spool", p.spool)("indices", p.indices)("preflight", p.preflight)("archive", p.archive)("products", p.products)(
        "database", p.database)("models", p.models);
    s.done();
  }
  {
    Section s(sub(j, "endpoints"), "endpoints.");
    auto& e = c.endpoints;
    s("ingest", e.ingest)("scalar", e.scalar)("euler", e.euler)("products", e.products)("input", e.input)("heartbeat_s",
                                                                                                         e.heartbeat_s);
    s.done();
  }
  {
    Section s(sub(j, "ingest"), "ingest.");
    s("reorder_window_s", c.ingest.reorder_window_s)("day_grace_s", c.ingest.day_grace_s)("idle_complete_s",
                                                                                         c.ingest.idle_complete_s)(
        "poll_ms", c.ingest.poll_ms)("mission_start", c.ingest.mission_start)("mission_end", c.ingest.mission_end)(
        "max_time_jump_s", c.ingest.max_time_jump_s)("max_future_s", c.ingest.max_future_s)("dedup_horizon_s",
                                                                                             c.ingest.dedup_horizon_s)(
        "live_rotate_s", c.ingest.live_rotate_s)("live_rotate_octets", c.ingest.live_rotate_octets)(
        "live_max_octets", c.ingest.live_max_octets)("live_peer_junk_octets_per_s", c.ingest.live_peer_junk_octets_per_s);
    s.done();
  }
  {
    Section s(sub(j, "scalar"), "scalar.");
    s("time_shift", c.scalar.time_shift)("hk_coupling", c.scalar.hk_coupling)("temperature_terms", c.scalar.temperature_terms)(
        "huber_k", c.scalar.huber_k)("min_pairs", c.scalar.min_pairs);
    s.done();
  }
  {
    Section s(sub(j, "euler"), "euler.");
    s("models", c.euler.models)("model_nmax", c.euler.model_nmax)("segment_days", c.euler.segment_days)(
        "selection", c.euler.selection)("external", c.euler.external)("geometry_cache", c.euler.geometry_cache)(
        "geometry_cache_days", c.euler.geometry_cache_days);
    s.done();
  }
  {
    Section s(sub(j, "calibration"), "calibration.");
    s("model", c.calibration.model)("knot_spacing_days", c.calibration.knot_spacing_days)(
        "window_days", c.calibration.window_days)("apply", c.calibration.apply);
    s.done();
  }
  {
    Section s(sub(j, "products"), "products.");
    s("format", c.products.format)("settle_s", c.products.settle_s);
    s.done();
  }
  {
    Section s(sub(j, "security"), "security.");
    s("key", c.security.key)("server_public_key", c.security.server_public_key)("authorized_keys", c.security.authorized_keys);
    s.done();
  }
  {
    Section s(sub(j, "web"), "web.");
    s("listen", c.web.listen)("dygraphs", c.web.dygraphs)("status_interval_s", c.web.status_interval_s);
    s.done();
  }
  {
    Section s(sub(j, "logging"), "logging.");
    s("level", c.logging.level)("max_repeats_per_minute", c.logging.max_repeats_per_minute);
    s.done();
  }
  c.validate();
  return c;
}

Config Config::read(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot open configuration file");
  try {
    return from_json(fgmcal::json_strict::parse(in));
  } catch (const json::parse_error& e) {
    throw ConfigError(path + ": not valid JSON: " + e.what());
  } catch (const fgmcal::json_strict::DuplicateKey& e) {
    throw ConfigError(path + ": " + e.what());
  } catch (const ConfigError& e) {
    throw ConfigError(path + ": " + e.what());
  }
}

void Config::validate() const {
  auto bad = [](const std::string& k, const std::string& why) { throw ConfigError("configuration key '" + k + "' " + why); };
  // Each number within a range that keeps every loop and buffer bounded; the error names it.
  auto range = [&](const char* k, double v, double lo, double hi) {
    if (!(v >= lo && v <= hi)) {
      bad(k, "must be in [" + fmt_number(lo) + ", " + fmt_number(hi) + "], got " + fmt_number(v));
    }
  };
  for (const auto& [k, v] : {std::pair{"endpoints.ingest", endpoints.ingest}, std::pair{"endpoints.scalar", endpoints.scalar},
                             std::pair{"endpoints.euler", endpoints.euler}, std::pair{"endpoints.products", endpoints.products},
                             std::pair{"endpoints.input", endpoints.input}}) {
    endpoint::Parsed parsed;
    try {
      parsed = endpoint::parse(v);
    } catch (const std::invalid_argument& e) {
      bad(k, std::string("must be a tcp://, ipc:// or inproc:// endpoint: ") + e.what());
    }
    // Every endpoint here is bound by one service, and libzmq binds '*', a numeric address or
    // an interface name: a host name would pass for local and then fail at bind.
    for (const auto& a : parsed.addresses) {
      if (!a.numeric && !a.interface && a.host != "*") {
        bad(k, "'" + v + "' names the host '" + a.host + "': the service that binds it needs an address ('*', a numeric "
               "address or an interface name); on this host write tcp://127.0.0.1:PORT");
      }
    }
    const bool local = endpoint::is_local(parsed);
    if (!local && (security.key.empty() || security.authorized_keys.empty())) {
      bad(k, "'" + v + "' is not on this host (an address it binds or connects to is not loopback): it needs CURVE keys (security.key and security.authorized_keys; "
                       "fgmcal keygen DIR writes them)");
    }
    if (!local && k != std::string("endpoints.input") && k != std::string("endpoints.products") &&
        security.server_public_key.empty()) {
      bad(k, "'" + v + "' is connected to by the other services: it needs security.server_public_key");
    }
  }
  range("endpoints.heartbeat_s", endpoints.heartbeat_s, 0.05, 3600.0);
  range("ingest.reorder_window_s", ingest.reorder_window_s, 0.0, 3600.0);
  range("ingest.day_grace_s", ingest.day_grace_s, 0.0, 7 * 86400.0);
  range("ingest.idle_complete_s", ingest.idle_complete_s, 0.0, 7 * 86400.0);
  range("ingest.poll_ms", ingest.poll_ms, 1, 1000);  // the stop flag is looked at every poll: SIGTERM within 1 s
  range("ingest.max_time_jump_s", ingest.max_time_jump_s, 60.0, 366 * 86400.0);
  range("ingest.max_future_s", ingest.max_future_s, 0.0, 366 * 86400.0);
  range("ingest.dedup_horizon_s", ingest.dedup_horizon_s, 0.0, 30 * 86400.0);
  range("ingest.live_rotate_s", ingest.live_rotate_s, 0.1, 3600.0);
  range("ingest.live_rotate_octets", static_cast<double>(ingest.live_rotate_octets), 65536.0, 4294967296.0);
  range("ingest.live_max_octets", static_cast<double>(ingest.live_max_octets), 1048576.0, 1099511627776.0);
  range("ingest.live_peer_junk_octets_per_s", static_cast<double>(ingest.live_peer_junk_octets_per_s), 1024.0, 1073741824.0);
  if (ingest.live_max_octets < 2 * ingest.live_rotate_octets)
    bad("ingest.live_max_octets", "must be at least twice ingest.live_rotate_octets");
  for (const auto& [k, v] : {std::pair{"ingest.mission_start", ingest.mission_start}, std::pair{"ingest.mission_end", ingest.mission_end}}) {
    if (!date_ok(v)) bad(k, "must be a date YYYY-MM-DD, not '" + v + "'");
  }
  if (ingest.mission_end <= ingest.mission_start) bad("ingest.mission_end", "must be after ingest.mission_start");
  range("scalar.huber_k", scalar.huber_k, 0.1, 100.0);
  range("scalar.min_pairs", static_cast<double>(scalar.min_pairs), 100, 1e8);
  if (euler.models.empty()) bad("euler.models", "must name at least one model file");
  range("euler.model_nmax", euler.model_nmax, 1, 133);
  range("euler.segment_days", euler.segment_days, 1.0 / 24.0, 366.0);
  if (euler.selection != "paper" && euler.selection != "night" && euler.selection != "none") {
    bad("euler.selection", "must be paper, night or none");
  }
  if (euler.external != "none" && euler.external != "dst") bad("euler.external", "must be none or dst");
  range("euler.geometry_cache_days", euler.geometry_cache_days, 0, 100000);
  if (calibration.model != "daily" && calibration.model != "spline") bad("calibration.model", "must be daily or spline");
  range("calibration.knot_spacing_days", calibration.knot_spacing_days, 1.0, 366.0);
  range("calibration.window_days", calibration.window_days, 1.0, 3660.0);
  if (calibration.apply != "best" && calibration.apply != "curve") bad("calibration.apply", "must be best or curve");
  if (products.format != "cdf" && products.format != "csv") bad("products.format", "must be cdf or csv");
  range("products.settle_s", products.settle_s, 0.0, 3600.0);
  {
    const auto colon = web.listen.rfind(':');
    int port = 0;
    if (colon == std::string::npos || colon == 0 ||
        std::from_chars(web.listen.data() + colon + 1, web.listen.data() + web.listen.size(), port).ec != std::errc{} ||
        port < 0 || port > 65535) {
      bad("web.listen", "must be host:port (e.g. 127.0.0.1:8600), not '" + web.listen + "'");
    }
  }
  range("web.status_interval_s", web.status_interval_s, 0.1, 3600.0);
  static const std::set<std::string> levels{"trace", "debug", "info", "warn", "error"};
  if (!levels.count(logging.level)) bad("logging.level", "must be trace, debug, info, warn or error");
  range("logging.max_repeats_per_minute", logging.max_repeats_per_minute, 1, 6000);
  for (const auto& [k, v] : {std::pair{"paths.spool", paths.spool}, std::pair{"paths.indices", paths.indices},
                             std::pair{"paths.preflight", paths.preflight}, std::pair{"paths.archive", paths.archive},
                             std::pair{"paths.products", paths.products}, std::pair{"paths.database", paths.database}}) {
    if (v.empty()) bad(k, "must not be empty");
  }
}

json Config::to_json() const {
  return {{"mission", mission},
          {"paths",
           {{"spool", paths.spool}, {"indices", paths.indices}, {"preflight", paths.preflight}, {"archive", paths.archive},
            {"products", paths.products}, {"database", paths.database}, {"models", paths.models}}},
          {"endpoints",
           {{"ingest", endpoints.ingest}, {"scalar", endpoints.scalar}, {"euler", endpoints.euler},
            {"products", endpoints.products}, {"input", endpoints.input}, {"heartbeat_s", endpoints.heartbeat_s}}},
          {"ingest",
           {{"reorder_window_s", ingest.reorder_window_s}, {"day_grace_s", ingest.day_grace_s},
            {"idle_complete_s", ingest.idle_complete_s}, {"poll_ms", ingest.poll_ms},
            {"mission_start", ingest.mission_start}, {"mission_end", ingest.mission_end},
            {"max_time_jump_s", ingest.max_time_jump_s}, {"max_future_s", ingest.max_future_s},
            {"dedup_horizon_s", ingest.dedup_horizon_s}, {"live_rotate_s", ingest.live_rotate_s},
            {"live_rotate_octets", ingest.live_rotate_octets}, {"live_max_octets", ingest.live_max_octets},
            {"live_peer_junk_octets_per_s", ingest.live_peer_junk_octets_per_s}}},
          {"scalar",
           {{"time_shift", scalar.time_shift}, {"hk_coupling", scalar.hk_coupling},
            {"temperature_terms", scalar.temperature_terms}, {"huber_k", scalar.huber_k}, {"min_pairs", scalar.min_pairs}}},
          {"euler",
           {{"models", euler.models}, {"model_nmax", euler.model_nmax}, {"segment_days", euler.segment_days},
            {"selection", euler.selection}, {"external", euler.external}, {"geometry_cache", euler.geometry_cache},
            {"geometry_cache_days", euler.geometry_cache_days}}},
          {"calibration",
           {{"model", calibration.model}, {"knot_spacing_days", calibration.knot_spacing_days},
            {"window_days", calibration.window_days}, {"apply", calibration.apply}}},
          {"products", {{"format", products.format}, {"settle_s", products.settle_s}}},
          {"security",
           {{"key", security.key}, {"server_public_key", security.server_public_key},
            {"authorized_keys", security.authorized_keys}}},
          {"web", {{"listen", web.listen}, {"dygraphs", web.dygraphs}, {"status_interval_s", web.status_interval_s}}},
          {"logging", {{"level", logging.level}, {"max_repeats_per_minute", logging.max_repeats_per_minute}}}};
}

Config Config::resolved(const std::string& base) const {
  namespace fs = std::filesystem;
  Config c = *this;
  auto fix = [&](std::string& p) {
    if (!p.empty() && fs::path(p).is_relative()) p = (fs::path(base) / p).lexically_normal().string();
  };
  for (std::string* p : {&c.paths.spool, &c.paths.indices, &c.paths.preflight, &c.paths.archive, &c.paths.products,
                         &c.paths.database, &c.paths.models, &c.security.key, &c.security.server_public_key}) {
    fix(*p);
  }
  for (auto& p : c.security.authorized_keys) fix(p);
  return c;
}

std::string Config::hash() const {
  // FNV-1a (64 bit) of the canonical JSON: stable across builds and machines.
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char ch : to_json().dump()) {
    h ^= ch;
    h *= 0x100000001b3ULL;
  }
  char b[24];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(h));
  return b;
}

std::string Config::archive_file(const std::string& date) const {
  return paths.archive + "/MSS1A_" + date + ".bin";
}

std::string Config::geometry_file(const std::string& date) const {
  return paths.archive + "/geometry/MSS1A_GEO_" + date + ".bin";
}

std::string Config::euler_bins_file(const std::string& start_utc) const {
  std::string key;
  for (char ch : start_utc)
    if (ch != ':' && ch != '-') key += ch;
  return paths.archive + "/euler-bins/" + key + ".bins";
}

}  // namespace fgmcal::config
