// The dashboard server (see dashboard.hpp).
#include "fgmcal/web/dashboard.hpp"

#include <httplib.h>
#include <stdlib.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <thread>

#include "fgmcal/core/time.hpp"
#include "fgmcal/report/history.hpp"
#include "fgmcal/telemetry/reader.hpp"
#include "fgmcal/version.hpp"
#include "edge.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace fgmcal::web {

const char* page_html();  // page.cpp

namespace {

double seconds_since(const std::string& iso_utc) {
  if (iso_utc.empty()) return NAN;
  try {
    const double then = time::TaiTime::parse_iso_utc(iso_utc).mjd2000_utc();
    const double now = time::TaiTime::parse_iso_utc(time::now_utc()).mjd2000_utc();
    return (now - then) * 86400.0;
  } catch (const std::exception&) {
    return NAN;
  }
}

// A JSON response body. Text from the request (an undecodable parameter such as %ff) may not be
// UTF-8: replaced, never an exception.
std::string body(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace) + "\n"; }

// The edge's counters (see edge.hpp).
std::string http_metrics(const Edge* s) {
  std::string m = "# HELP fgmcal_http_refused_total Connections refused by the dashboard's guards, by reason.\n"
                  "# TYPE fgmcal_http_refused_total counter\n";
  for (const auto& [why, n] : s->refused()) m += "fgmcal_http_refused_total{reason=\"" + std::string(why) + "\"} " + std::to_string(n) + "\n";
  return m;
}

// The database, opened read-only for one request; nullopt and the reason when it cannot be read.
struct Opened {
  std::unique_ptr<store::Store> store;
  std::string error;
};
Opened open_store(const std::string& path) {
  Opened o;
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    o.error = "database " + path + " does not exist yet: the pipeline services create it when they start";
    return o;
  }
  try {
    o.store = std::make_unique<store::Store>(path, store::Store::Mode::read_only);
    const int v = o.store->schema_version();
    if (v < store::kSchemaVersion) {
      o.error = "database " + path + " has schema version " + std::to_string(v) + ", this program reads version " +
                std::to_string(store::kSchemaVersion) + ": the pipeline services migrate it when they start";
      o.store.reset();
    }
  } catch (const std::exception& e) {
    o.error = std::string("database cannot be read: ") + e.what();
    o.store.reset();
  }
  return o;
}

std::string prometheus_label(const std::string& v) {
  std::string o;
  for (char c : v) {
    if (c == '\\' || c == '"') o += '\\';
    if (c == '\n') {
      o += "\\n";
      continue;
    }
    o += c;
  }
  return o;
}

// A service's recorded state that says it is up: idle between units, or inside a long one.
bool up(const std::string& state) { return state == "running" || state == "busy"; }

}  // namespace

json status_json(store::Store& s) {
  json j;
  j["now_utc"] = time::now_utc();
  j["software"] = kSoftware;
  j["schema_version"] = s.schema_version();
  // Services: their own records, with the age of the last one and what that means now.
  json services = json::array();
  for (const auto& st : s.service_status()) {
    const double age = seconds_since(st.heartbeat_utc);
    std::string now = st.state;
    // A service inside a long unit records "busy" with its heartbeat; either way, three records
    // missed mean it is silent (hung, or killed without recording "stopped").
    if (up(st.state) && !(age <= 3.0 * st.interval_s + 5.0)) now = "silent";
    services.push_back({{"service", st.service}, {"state", now}, {"recorded_state", st.state}, {"host", st.host},
                        {"pid", st.pid}, {"started_utc", st.started_utc}, {"heartbeat_utc", st.heartbeat_utc},
                        {"heartbeat_age_s", std::isfinite(age) ? json(age) : json()}, {"last_unit_kind", st.last_unit_kind},
                        {"last_unit", st.last_unit}, {"last_unit_utc", st.last_unit_utc}, {"units_done", st.units_done},
                        {"units_failed", st.units_failed}});
  }
  j["services"] = services;
  // Ingest totals and each service's lag behind it: complete days without the service's result.
  const auto days = s.ingest_days();
  std::set<std::string> complete;
  std::map<std::string, std::uint64_t> accepted, rejected;
  std::uint64_t duplicates = 0;
  for (const auto& d : days) {
    if (d.complete) complete.insert(d.date);
    for (const auto& [apid, c] : d.counts.items()) {
      if (!c.is_object()) continue;  // an unreadable record (named in unreadable_records)
      accepted[apid] += c.value("valid", std::uint64_t{0});
      duplicates += c.value("duplicates", std::uint64_t{0});
    }
    for (const auto& [why, n] : d.rejected.items())
      if (n.is_number()) rejected[why] += n.get<std::uint64_t>();
  }
  std::set<std::string> scalar, euler, products;
  for (const auto& r : s.scalar_days()) scalar.insert(r.date);
  for (const auto& e : s.euler_segments()) euler.insert(e.start_utc.substr(0, 10));
  for (const auto& p : s.products()) products.insert(p.date);
  auto behind = [&](const std::set<std::string>& done) {
    long n = 0;
    for (const auto& d : complete) n += done.count(d) ? 0 : 1;
    return n;
  };
  j["ingest"] = {{"days", days.size()}, {"days_complete", complete.size()},
                 {"last_day", days.empty() ? json() : json(days.back().date)},
                 {"packets_accepted", accepted}, {"packets_rejected", rejected}, {"duplicates", duplicates}};
  j["lag_days"] = {{"scalar", behind(scalar)}, {"euler", behind(euler)}, {"products", behind(products)}};
  j["results"] = {{"scalar_days", scalar.size()}, {"euler_segments", euler.size()}, {"products", products.size()}};
  j["failures"] = s.failures().size();
  j["unreadable_records"] = s.unreadable();  // damaged rows, named: shown as such, the others served
  return j;
}

std::string metrics_text(store::Store& s) {
  const json st = status_json(s);
  std::ostringstream m;
  auto head = [&](const char* name, const char* type, const char* help) {
    m << "# HELP " << name << ' ' << help << "\n# TYPE " << name << ' ' << type << '\n';
  };
  head("fgmcal_packets_accepted_total", "counter", "Telemetry packets accepted by ingest, by APID.");
  for (const auto& [apid, n] : st["ingest"]["packets_accepted"].items())
    m << "fgmcal_packets_accepted_total{apid=\"" << prometheus_label(apid) << "\"} " << n.get<std::uint64_t>() << '\n';
  head("fgmcal_packets_rejected_total", "counter", "Telemetry packets rejected by ingest, by reason.");
  // Every reason, also those not seen yet, so that a rate query has a series from the start.
  std::map<std::string, std::uint64_t> rejected;
  for (const auto& [why, n] : telemetry::RejectStats{}.by_reason()) rejected[why] = 0;
  for (const auto& [why, n] : st["ingest"]["packets_rejected"].items()) rejected[why] = n.get<std::uint64_t>();
  for (const auto& [why, n] : rejected) m << "fgmcal_packets_rejected_total{reason=\"" << prometheus_label(why) << "\"} " << n << '\n';
  head("fgmcal_packets_duplicate_total", "counter", "Telemetry packets dropped as duplicates.");
  m << "fgmcal_packets_duplicate_total " << st["ingest"]["duplicates"].get<std::uint64_t>() << '\n';
  head("fgmcal_live_input_refused_total", "counter",
       "Live input refused by ingest, by reason (live_frame: not a bus message; live_rate: junk beyond the peer's "
       "rate; curve_unauthenticated: failed CURVE handshakes).");
  {
    std::map<std::string, std::uint64_t> refused{{"live_frame", 0}, {"live_rate", 0}, {"curve_unauthenticated", 0}};
    if (const auto c = s.cursor("ingest", "live_rejected")) {
      const json j = json::parse(*c, nullptr, false);
      if (j.is_object())
        for (auto it = j.begin(); it != j.end(); ++it)
          if (it.value().is_number_unsigned()) refused[it.key()] = it.value().get<std::uint64_t>();
    }
    for (const auto& [why, n] : refused)
      m << "fgmcal_live_input_refused_total{reason=\"" << prometheus_label(why) << "\"} " << n << '\n';
  }
  head("fgmcal_curve_unauthenticated_total", "counter",
       "Failed CURVE handshakes on each service's bus publisher (ingest's live input: fgmcal_live_input_refused_total).");
  for (const char* svc : {"ingest", "scalar", "euler", "products"}) {
    const auto c = s.cursor(svc, "curve_unauthenticated");
    m << "fgmcal_curve_unauthenticated_total{service=\"" << svc << "\"} " << (c ? *c : std::string("0")) << '\n';
  }
  head("fgmcal_records_unreadable", "gauge", "Records of the database whose JSON does not parse (named in /api/status).");
  m << "fgmcal_records_unreadable " << st["unreadable_records"].size() << '\n';
  head("fgmcal_ingest_dates_complete", "gauge", "UTC dates (days of data) declared complete by ingest.");
  m << "fgmcal_ingest_dates_complete " << st["ingest"]["days_complete"].get<std::size_t>() << '\n';
  head("fgmcal_units_failed", "gauge", "Units of work (days, segments, products, files) failing now, by kind.");
  std::map<std::string, long> failed{{"scalar_day", 0}, {"euler_segment", 0}, {"product", 0}, {"spool", 0}, {"index_file", 0}};
  for (const auto& f : s.failures()) ++failed[f.kind];
  for (const auto& [kind, n] : failed) m << "fgmcal_units_failed{kind=\"" << prometheus_label(kind) << "\"} " << n << '\n';
  head("fgmcal_service_dates_behind", "gauge", "Complete ingest dates (days of data) without the service's result.");
  for (const auto& [svc, n] : st["lag_days"].items())
    m << "fgmcal_service_dates_behind{service=\"" << svc << "\"} " << n.get<long>() << '\n';
  head("fgmcal_service_heartbeat_age_seconds", "gauge", "Seconds since the service last recorded its state.");
  for (const auto& sv : st["services"]) {
    if (sv["heartbeat_age_s"].is_number())
      m << "fgmcal_service_heartbeat_age_seconds{service=\"" << prometheus_label(sv["service"]) << "\"} "
        << sv["heartbeat_age_s"].get<double>() << '\n';
  }
  head("fgmcal_service_up", "gauge", "1 when the service is running and recording its state, 0 otherwise.");
  for (const auto& sv : st["services"])
    m << "fgmcal_service_up{service=\"" << prometheus_label(sv["service"]) << "\"} " << (up(sv["state"].get<std::string>()) ? 1 : 0) << '\n';
  head("fgmcal_service_units_done_total", "counter", "Units of work done since the service started.");
  for (const auto& sv : st["services"])
    m << "fgmcal_service_units_done_total{service=\"" << prometheus_label(sv["service"]) << "\"} " << sv["units_done"].get<long>() << '\n';
  return m.str();
}

Dashboard::Dashboard(Options o) : o_(std::move(o)), server_(std::make_unique<httplib::Server>()) {
  auto& sv = *server_;
  // Every request reaches httplib whole, through the edge, one per connection.
  sv.new_task_queue = [] { return new httplib::ThreadPool(8); };
  sv.set_keep_alive_max_count(1);
  sv.set_payload_max_length(64 * 1024);
  const std::string db = o_.database;
  // An error that escaped a handler: 500 with a JSON body naming it, never the text in a header.
  sv.set_exception_handler([](const httplib::Request& req, httplib::Response& res, std::exception_ptr ep) {
    std::string why = "internal error";
    try {
      std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      why = e.what();
    } catch (...) {
    }
    spdlog::warn("event=http_exception path={} error={}", req.path, why);
    res.status = 500;
    res.set_content(body(json({{"error", why}})), "application/json");
  });
  // Every other path: a JSON 404, as every endpoint answers JSON.
  sv.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;
    res.set_content(body(json({{"error", res.status == 404 ? "no such endpoint" : "request refused"}, {"status", res.status},
                                {"path", req.path}})),
                    "application/json");
  });
  sv.set_logger([](const httplib::Request& req, const httplib::Response& res) {
    if (res.status >= 500) spdlog::warn("event=http_error path={} status={}", req.path, res.status);
  });
  auto unavailable = [](httplib::Response& res, const std::string& why) {
    res.status = 503;
    res.set_header("Retry-After", "5");
    res.set_content(body(json({{"error", why}})), "application/json");
  };
  sv.Get("/", [](const httplib::Request&, httplib::Response& res) {
    res.set_header("Cache-Control", "no-store");
    res.set_content(page_html(), "text/html; charset=utf-8");
  });
  sv.Get("/api/status", [db, unavailable](const httplib::Request&, httplib::Response& res) {
    Opened o = open_store(db);
    if (!o.store) return unavailable(res, o.error);
    try {
      json j = status_json(*o.store);
      j["database"] = db;
      res.set_content(body(j), "application/json");
    } catch (const std::exception& e) {
      unavailable(res, e.what());
    }
  });
  for (const char* kind :
       {"scalar", "scalar_curve", "euler", "euler_curve", "ingest", "products", "applied", "failures", "residuals", "inversions",
        "periodogram"}) {
    const std::string k = kind;
    sv.Get("/api/" + k, [db, k, unavailable](const httplib::Request& req, httplib::Response& res) {
      static const std::regex date(R"(\d{4}-\d{2}-\d{2})");
      const std::string from = req.get_param_value("from"), to = req.get_param_value("to");
      for (const auto& d : {from, to}) {
        if (!d.empty() && !std::regex_match(d, date)) {
          res.status = 400;
          res.set_content(body(json({{"error", "from and to must be dates YYYY-MM-DD, not '" + d + "'"}})), "application/json");
          return;
        }
      }
      Opened o = open_store(db);
      if (!o.store) return unavailable(res, o.error);
      try {
        res.set_content(body(report::history_json(*o.store, k, from, to)), "application/json");
      } catch (const std::exception& e) {
        unavailable(res, e.what());
      }
    });
  }
  const std::unique_ptr<Edge>* edge = &edge_;
  sv.Get("/metrics", [db, edge](const httplib::Request&, httplib::Response& res) {
    Opened o = open_store(db);
    if (!o.store) {
      // Scrapable even then: the database is reported as not readable.
      res.set_content("# HELP fgmcal_database_readable 1 when the pipeline database can be read.\n"
                      "# TYPE fgmcal_database_readable gauge\nfgmcal_database_readable 0\n",
                      "text/plain; version=0.0.4; charset=utf-8");
      return;
    }
    try {
      res.set_content("# HELP fgmcal_database_readable 1 when the pipeline database can be read.\n"
                      "# TYPE fgmcal_database_readable gauge\nfgmcal_database_readable 1\n" +
                          metrics_text(*o.store) + (*edge ? http_metrics(edge->get()) : std::string()),
                      "text/plain; version=0.0.4; charset=utf-8");
    } catch (const std::exception& e) {
      res.status = 503;
      res.set_content(std::string("# error: ") + e.what() + "\n", "text/plain");
    }
  });
  // A day's product file, or (with a file name) any file its record lists: the calibration
  // product (CDF and JSON) and each file's .sha256 sidecar. Only listed files are served.
  const auto serve = [db, unavailable](const httplib::Request& req, httplib::Response& res) {
    Opened o = open_store(db);
    if (!o.store) return unavailable(res, o.error);
    const std::string date = req.matches[1];
    const std::string name = req.matches.size() > 2 ? std::string(req.matches[2]) : std::string();
    const auto ps = o.store->products(date, "");
    if (ps.empty() || ps.front().date != date) {
      res.status = 404;
      res.set_content(json({{"error", "no product for " + date}}).dump() + "\n", "application/json");
      return;
    }
    fs::path p = ps.front().path;
    if (!name.empty()) {
      p.clear();
      for (const auto& f : ps.front().files)
        if (f.contains("path") && fs::path(f.at("path").get<std::string>()).filename() == name) p = f.at("path").get<std::string>();
      if (p.empty()) {
        res.status = 404;
        res.set_content(json({{"error", name + " is not a file of the product of " + date}}).dump() + "\n", "application/json");
        return;
      }
    }
    std::error_code ec;
    const auto size = fs::file_size(p, ec);
    auto in = std::make_shared<std::ifstream>(p, std::ios::binary);
    if (ec || !*in) {
      res.status = 404;
      res.set_content(json({{"error", p.filename().string() + ": not found on disk"}}).dump() + "\n", "application/json");
      return;
    }
    const std::string ext = p.extension().string();
    const char* type = ext == ".cdf" ? "application/x-cdf" : ext == ".json" ? "application/json" : ext == ".csv" ? "text/csv" : "text/plain";
    res.set_header("Content-Disposition", "attachment; filename=\"" + p.filename().string() + "\"");
    res.set_content_provider(size, type, [in](std::size_t offset, std::size_t length, httplib::DataSink& sink) {
      std::vector<char> buf(std::min<std::size_t>(length, 1 << 20));
      in->seekg(static_cast<std::streamoff>(offset));
      in->read(buf.data(), static_cast<std::streamsize>(buf.size()));
      sink.write(buf.data(), static_cast<std::size_t>(in->gcount()));
      return in->gcount() > 0;
    });
  };
  sv.Get(R"(/products/(\d{4}-\d{2}-\d{2}))", serve);
  sv.Get(R"(/products/(\d{4}-\d{2}-\d{2})/(MSS1A_[A-Za-z0-9_.]+))", serve);
  if (!sv.set_mount_point("/js", o_.dygraphs)) {
    spdlog::warn("event=dygraphs_missing folder={}: the charts need Debian's libjs-dygraphs", o_.dygraphs);
  }
}

Dashboard::~Dashboard() {
  std::error_code ec;
  if (!socket_dir_.empty()) fs::remove_all(socket_dir_, ec);
}

void Dashboard::bind() {
  edge_ = std::make_unique<Edge>(o_.host, o_.port);
  port_ = edge_->port();
  std::string dir = (fs::temp_directory_path() / "fgmcal-web-XXXXXX").string();
  if (!::mkdtemp(dir.data())) throw std::runtime_error("cannot make a private folder for the dashboard's socket");
  socket_dir_ = dir;
  server_->set_address_family(AF_UNIX);
  if (!server_->bind_to_port(socket_dir_ + "/http.sock", 80))
    throw std::runtime_error("cannot listen on " + socket_dir_ + "/http.sock");
}

void Dashboard::serve() {
  std::thread inner([this] { server_->listen_after_bind(); });
  edge_->serve(socket_dir_ + "/http.sock");
  server_->stop();
  inner.join();
  std::error_code ec;
  fs::remove_all(socket_dir_, ec);
}

void Dashboard::stop() {
  if (edge_) edge_->stop();
}

}  // namespace fgmcal::web
