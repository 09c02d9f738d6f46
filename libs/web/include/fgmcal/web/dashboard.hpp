// The dashboard service (fgmcal-web): an HTTP server (cpp-httplib) that reads
// the pipeline database and never writes it. Every request opens the
// database read-only on its own (SQLite WAL: readers never block the writer),
// so the server follows the pipeline live and survives a database that is
// missing or being migrated: the page says so, the API answers 503 with the
// reason, and the next request tries again.
//
//   /                 the dashboard (service state, ingest per day, parameter and
//                     Euler charts with dygraphs, latest products, failures)
//   /api/status       the services' state, lag behind ingest, totals
//   /api/scalar, /api/euler, /api/ingest, /api/products, /api/failures
//                     the records of `fgmcal history --format json` (?from=&to=)
//   /metrics          Prometheus text exposition format
//   /products/DATE    the day's product file (only files named in the database)
//   /js/…             Debian's libjs-dygraphs, from its installed folder
#pragma once

#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "fgmcal/store/store.hpp"

namespace httplib {
class Server;
}

namespace fgmcal::web {

class Edge;  // edge.hpp

struct Options {
  std::string database;                                   ///< the pipeline database (read only)
  std::string host = "127.0.0.1";
  int port = 8600;                                        ///< 0: any free port (see Dashboard::port)
  std::string dygraphs = "/usr/share/javascript/dygraphs";
};

/// The numbers behind /api/status (exposed for the tests): services with their
/// heartbeat age and state now (running, silent, stopped), ingest totals, the
/// lag of each service behind ingest in days, the failures.
nlohmann::json status_json(store::Store& s);
/// The /metrics text.
std::string metrics_text(store::Store& s);

class Dashboard {
 public:
  explicit Dashboard(Options o);
  ~Dashboard();
  Dashboard(const Dashboard&) = delete;
  Dashboard& operator=(const Dashboard&) = delete;
  /// Binds (throws std::runtime_error naming the address when it cannot).
  void bind();
  /// Serves until stop(); call bind() first.
  void serve();
  void stop();
  [[nodiscard]] int port() const { return port_; }

 private:
  Options o_;
  std::unique_ptr<httplib::Server> server_;  // behind the edge, on a Unix socket of its own
  std::unique_ptr<Edge> edge_;               // the address clients connect to (see edge.hpp)
  std::string socket_dir_;
  int port_ = 0;
};

}  // namespace fgmcal::web
