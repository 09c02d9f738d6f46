// Operators' tools on the pipeline database (opened read-only, so they can
// run while the pipeline writes): `fgmcal history`, `fgmcal trend`,
// `fgmcal periodogram`.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "fgmcal/calib/daily.hpp"
#include "fgmcal/calib/stability.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/euler/euler.hpp"
#include "fgmcal/euler/run.hpp"
#include "fgmcal/report/history.hpp"
#include "fgmcal/report/series.hpp"
#include "fgmcal/store/store.hpp"
#include "fgmcal/telemetry/reader.hpp"

namespace fgmcal::cli {
namespace {

struct HistoryArgs {
  std::string db, what, from, to, format = "table";
};

// One flat row per record for table and CSV output.
struct Table {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::vector<std::string> notes;  ///< printed under the table (format table): what a cell cannot say
};

std::string num(const nlohmann::json& v, int digits = 7) {
  if (!v.is_number()) return v.is_null() ? "" : v.dump();
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", digits, v.get<double>());
  return b;
}

// A value with a fixed number of decimals, so that a column's decimal points line up;
// "-" where there is no value.
std::string fixed(double x, int decimals) {
  if (!std::isfinite(x)) return "-";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, x);
  return b;
}

void print_shown(const Table& t) {
  std::vector<std::size_t> w(t.header.size());
  std::vector<bool> numeric(t.header.size(), true);
  for (std::size_t i = 0; i < w.size(); ++i) w[i] = t.header[i].size();
  for (const auto& r : t.rows)
    for (std::size_t i = 0; i < r.size(); ++i) {
      w[i] = std::max(w[i], r[i].size());
      char* end = nullptr;
      if (!r[i].empty() && r[i] != "-") {
        std::strtod(r[i].c_str(), &end);
        numeric[i] = numeric[i] && end && *end == '\0';
      }
    }
  // Wrapped by design: the columns in blocks that fit 100 characters, each block keyed by
  // the first column; numbers right-aligned.
  constexpr std::size_t kWidth = 100;
  std::vector<std::pair<std::size_t, std::size_t>> blocks;
  for (std::size_t i = 1, used = w[0] + 1, from = 1; i <= w.size(); ++i) {
    if (i == w.size() || used + w[i] + 1 > kWidth) {
      blocks.emplace_back(from, i);
      if (i == w.size()) break;
      from = i;
      used = w[0] + 1;
    }
    used += w[i] + 1;
  }
  if (w.size() == 1) blocks = {{1, 1}};
  auto cell = [&](std::size_t i, const std::string& v, bool last) {
    const int width = static_cast<int>(w[i]);
    if (last && !numeric[i]) {
      std::printf("%s", v.c_str());
    } else {
      std::printf(numeric[i] ? "%*s" : "%-*s", width, v.c_str());
    }
    std::printf(last ? "\n" : " ");
  };
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    if (b > 0) std::printf("\n");
    const auto [from, to] = blocks[b];
    cell(0, t.header[0], from == to);
    for (std::size_t i = from; i < to; ++i) cell(i, t.header[i], i + 1 == to);
    for (const auto& r : t.rows) {
      cell(0, r[0], from == to);
      for (std::size_t i = from; i < to && i < r.size(); ++i) cell(i, r[i], i + 1 == to);
    }
  }
  if (!t.notes.empty()) std::printf("\n");
  for (const auto& n : t.notes) std::fputs(cli::wrap(n, 0, 4).c_str(), stdout);
}

void print(const Table& t, const std::string& format) {
  if (format == "csv") {
    for (std::size_t i = 0; i < t.header.size(); ++i) std::printf("%s%s", i ? "," : "", t.header[i].c_str());
    std::printf("\n");
    for (const auto& r : t.rows) {
      for (std::size_t i = 0; i < r.size(); ++i) std::printf("%s%s", i ? "," : "", r[i].c_str());
      std::printf("\n");
    }
    return;
  }
  // A key column too wide to repeat in each block of 100 characters: shortened in the table
  // (whole in CSV and JSON), with the whole keys listed under it.
  constexpr std::size_t kKeyMax = 36;
  Table shown = t;
  for (auto& r : shown.rows)
    if (!r.empty() && r[0].size() > kKeyMax) {
      shown.notes.push_back(r[0].substr(0, kKeyMax - 3) + "...: " + r[0]);
      r[0] = r[0].substr(0, kKeyMax - 3) + "...";
    }
  print_shown(shown);
}

void run_history(const HistoryArgs& a) {
  store::Store s(a.db, store::Store::Mode::read_only);
  if (a.format != "table" && a.format != "csv" && a.format != "json") {
    throw std::invalid_argument("--format must be table, csv or json");
  }
  if (a.format == "json") {  // the same records as the dashboard's /api/*
    std::printf("%s\n", report::history_json(s, a.what, a.from, a.to).dump(1).c_str());
    return;
  }
  Table t;
  if (a.what == "scalar") {
    t.header = {"date", "usable", "n_used", "rms_nT", "b1_nT", "b2_nT", "b3_nT", "S1", "S2", "S3",
                "u1_deg", "u2_deg", "u3_deg", "computed_utc"};
    for (const auto& rec : s.scalar_days(a.from, a.to)) {
      const calib::DayRecord r = calib::read_day_record(rec.record);
      const auto& p = r.parameters;
      auto v = [&](double x, int decimals) { return r.usable ? fixed(x, decimals) : std::string("-"); };
      t.rows.push_back({r.date, r.usable ? "yes" : "no", num(rec.record.value("n_used", nlohmann::json())),
                        v(r.rms_nT, 4), v(p.offsets_nT[0], 4), v(p.offsets_nT[1], 4), v(p.offsets_nT[2], 4),
                        v(p.sensitivities[0], 8), v(p.sensitivities[1], 8), v(p.sensitivities[2], 8),
                        v(p.nonorthogonality_deg[0], 6), v(p.nonorthogonality_deg[1], 6), v(p.nonorthogonality_deg[2], 6),
                        rec.computed_utc});
    }
  } else if (a.what == "euler" || a.what == "residuals") {
    const bool res = a.what == "residuals";
    t.header = res ? std::vector<std::string>{"start_utc", "kind", "component", "n", "mean_nT", "std_nT", "rms_nT"}
                   : std::vector<std::string>{"start_utc", "end_utc", "usable", "n_used", "alpha_deg", "beta_deg", "gamma_deg",
                                              "sigma_alpha_arcsec", "sigma_beta_arcsec", "sigma_gamma_arcsec",
                                              "ascending_node_mlt_h"};
    for (const auto& r : s.euler_segments(a.from, a.to)) {
      if (res) {
        for (const auto& [kind, comps] : r.residuals.items())
          for (const auto& [c, v] : comps.items())
            t.rows.push_back({r.start_utc, kind, c, num(v["n"]), fixed(v.value("mean", NAN), 4),
                              fixed(v.value("std", NAN), 4), fixed(v.value("rms", NAN), 4)});
        continue;
      }
      const euler::SegmentSummary e = euler::read_segment_record(r.record);
      auto v = [&](double x, int decimals) { return e.usable ? fixed(x, decimals) : std::string("-"); };
      if (!e.usable) t.notes.push_back("not usable: " + e.start_utc + ": " + r.record.value("reason", std::string("(no reason recorded)")));
      t.rows.push_back({e.start_utc, e.end_utc, e.usable ? "yes" : "no", num(r.record.value("n_used", nlohmann::json())),
                        v(e.euler_deg[0], 7), v(e.euler_deg[1], 7), v(e.euler_deg[2], 7), v(e.sigma_correlated_arcsec[0], 3),
                        v(e.sigma_correlated_arcsec[1], 3), v(e.sigma_correlated_arcsec[2], 3), fixed(e.ascending_node_mlt_h, 2)});
    }
  } else if (a.what == "ingest") {
    // Valid packets per APID, then the packets dropped: duplicates, conflicts, and rejected by reason.
    static const char* apids[] = {"FGM", "CDSM", "ASC", "GPS", "VFM", "HK"};
    t.header = {"date", "complete", "FGM", "CDSM", "ASC", "GPS", "VFM", "HK", "dup", "confl"};
    const auto reasons = telemetry::RejectStats{}.by_reason();
    for (const auto& [why, n] : reasons) t.header.push_back(why);
    for (const auto& r : s.ingest_days(a.from, a.to)) {
      std::vector<std::string> row{r.date, r.complete ? "yes" : "no"};
      std::uint64_t dup = 0, conflicts = 0;
      for (const char* apid : apids) {
        const nlohmann::json c = r.counts.contains(apid) ? r.counts[apid] : nlohmann::json::object();
        row.push_back(num(c.value("valid", nlohmann::json(0))));
        dup += c.value("duplicates", std::uint64_t{0});
        conflicts += c.value("conflicts", std::uint64_t{0});
      }
      row.push_back(std::to_string(dup));
      row.push_back(std::to_string(conflicts));
      for (const auto& [why, n] : reasons) row.push_back(std::to_string(r.rejected.value(why, std::uint64_t{0})));
      t.rows.push_back(row);
    }
  } else if (a.what == "inversions") {
    // The days the data cover (inclusive), not the period the configuration asked for.
    t.header = {"name", "data_first", "data_last", "alpha_deg", "beta_deg", "gamma_deg", "s_alpha\"", "s_beta\"",
                "s_gamma\"", "converged", "values", "computed_utc"};
    for (const auto& r : s.inversions(a.from, a.to)) {
      const nlohmann::json dp = r.report.value("data_period", nlohmann::json::object());
      const std::string first = dp.value("first", r.period_start), last = dp.value("last", r.period_end);
      t.rows.push_back({r.name, first, last, fixed(r.euler_deg[0], 7), fixed(r.euler_deg[1], 7),
                        fixed(r.euler_deg[2], 7), fixed(r.sigma_arcsec[0], 3), fixed(r.sigma_arcsec[1], 3),
                        fixed(r.sigma_arcsec[2], 3), r.converged ? "yes" : "no", std::to_string(r.n_values), r.computed_utc});
    }
  } else if (a.what == "periodogram") {
    t.header = {"param", "n", "period_days", "power", "false_alarm", "computed_utc"};
    for (const auto& p : s.periodograms()) {
      t.rows.push_back({p.param, std::to_string(p.n), fixed(p.period_days, 2), fixed(p.power, 4), num(p.false_alarm, 3),
                        p.computed_utc});
    }
  } else if (a.what == "indices") {
    t.header = {"path", "format", "values", "problems", "checked_utc"};
    for (const auto& f : s.index_files()) {
      t.rows.push_back({f.path, f.format, std::to_string(f.values), std::to_string(f.problems.size()), f.checked_utc});
    }
  } else if (a.what == "products") {
    // One row per file of each day's product (the sidecars hold the SHA-256 shown).
    t.header = {"date", "BB", "VV", "kind", "rows", "file", "sha256", "written_utc"};
    for (const auto& p : s.products(a.from, a.to)) {
      const auto files = p.files.empty() ? nlohmann::json::array({{{"kind", "product"}, {"path", p.path}, {"sha256", p.sha256}}}) : p.files;
      for (const auto& f : files) {
        if (f.value("kind", "") == "sha256") continue;
        const std::string path = f.at("path");
        const auto [bb, vv] = report::baseline_and_file_version(path);
        t.rows.push_back({p.date, bb, vv, f.value("kind", ""), path == p.path ? std::to_string(p.rows) : "",
                          std::filesystem::path(path).filename().string(), f.value("sha256", "").substr(0, 16), p.written_utc});
      }
    }
  } else if (a.what == "applied") {
    // What each day's product applies (its calibration product): the sources here, the reasons under the table.
    t.header = {"date", "scalar_model", "scalar_applies", "euler_model", "euler_applies"};
    for (const auto& r : report::history_json(s, "applied", a.from, a.to)) {
      if (r.contains("unreadable")) {
        t.rows.push_back({r["date"], "-", "-", "-", "-"});
        t.notes.push_back(r["date"].get<std::string>() + ": " + r["unreadable"].get<std::string>());
        continue;
      }
      std::string spans;
      for (const auto& sp : r["euler"]["spans"]) spans += (spans.empty() ? "" : ",") + sp.value("source", std::string());
      t.rows.push_back({r["date"], r["scalar"]["model"], r["scalar"]["source"], r["euler"]["model"], spans});
      t.notes.push_back(r["date"].get<std::string>() + " scalar: " + r["scalar"]["why"].get<std::string>());
      for (const auto& sp : r["euler"]["spans"]) {
        char b[48];
        std::snprintf(b, sizeof b, " euler %05.0f-%05.0f s: ", sp.value("from_s", 0.0), sp.value("to_s", 0.0));
        t.notes.push_back(r["date"].get<std::string>() + b + sp.value("why", std::string()));
      }
    }
  } else if (a.what == "failures") {
    t.header = {"kind", "unit", "attempts", "first_utc", "last_utc", "reason"};
    for (const auto& f : s.failures()) {
      t.rows.push_back({f.kind, f.unit, std::to_string(f.attempts), f.first_utc, f.last_utc, f.reason});
    }
  } else if (a.what == "status") {
    t.header = {"service", "state", "pid", "started_utc", "heartbeat_utc", "done", "failed", "last_unit"};
    for (const auto& st : s.service_status()) {
      t.rows.push_back({st.service, st.state, std::to_string(st.pid), st.started_utc, st.heartbeat_utc,
                        std::to_string(st.units_done), std::to_string(st.units_failed), st.last_unit_kind + " " + st.last_unit});
    }
  } else {
    throw std::invalid_argument("history: unknown record kind '" + a.what +
                                "'; one of scalar, euler, ingest, residuals, periodogram, indices, inversions, products, "
                                "applied, failures, status");
  }
  print(t, a.format);
}

struct TrendArgs {
  std::string db, param, from, to, model = "daily";
  bool json = false;
};

void run_trend(const TrendArgs& a) {
  store::Store s(a.db, store::Store::Mode::read_only);
  const report::Series ser = [&] {
    try {
      return report::parameter_series(s, a.param, a.from, a.to, a.model);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("--param: ") + e.what());
    }
  }();
  const auto& day = ser.day;
  const auto& ts = ser.t_sensor;
  // A trend needs three usable points (two for the line, one for its scatter).
  if (day.size() < 3) {
    if (a.json) {
      std::printf("%s\n", nlohmann::json({{"param", a.param}, {"n", day.size()}, {"usable", false},
                                          {"reason", "fewer than 3 usable points"}, {"mean", nullptr},
                                          {"slope_per_day", nullptr}, {"slope_sigma_per_day", nullptr},
                                          {"std_about_trend", nullptr}})
                              .dump(1)
                              .c_str());
    }
    std::fprintf(stderr, "fgmcal trend: %s not usable: %zu usable points in the database, a trend needs 3\n",
                 a.param.c_str(), day.size());
    throw CLI::RuntimeError(2);
  }
  const calib::Trend t = report::trend_of(ser);
  nlohmann::json j = {{"param", a.param},       {"n", t.n},
                      {"usable", true},         {"mean", t.mean},         {"slope_per_day", t.slope_per_day},
                      {"slope_sigma_per_day", t.slope_sigma}, {"std_about_trend", t.std_about_trend}};
  if (!ts.empty()) {
    j["correlation_t_sensor"] = t.corr_t_sensor;
    j["correlation_t_electronics"] = t.corr_t_electronics;
  }
  if (a.json) {
    std::printf("%s\n", j.dump(1).c_str());
    return;
  }
  // Two lines within 100 columns, in the parameter's unit.
  const std::string u = report::unit_of(a.param), unit_s = u.empty() ? "" : " " + u;
  const char* unit = unit_s.c_str();
  std::printf("%s over %zu points: mean %.9g%s, slope %.4g ± %.2g%s per day\n", a.param.c_str(), t.n, t.mean, unit,
              t.slope_per_day, t.slope_sigma, unit);
  std::printf("  scatter about the trend %.4g%s", t.std_about_trend, unit);
  if (!ts.empty()) std::printf(", correlation with T_sensor %.3f, T_electronics %.3f", t.corr_t_sensor, t.corr_t_electronics);
  std::printf("\n");
}

void run_periodogram(const TrendArgs& a) {
  store::Store s(a.db, store::Store::Mode::read_only);
  if (a.param != "alpha" && a.param != "beta" && a.param != "gamma") {
    throw std::invalid_argument("--param: alpha, beta or gamma");
  }
  const report::Series ser = report::parameter_series(s, a.param, a.from, a.to);
  const auto& day = ser.day;
  const euler::Periodogram p = report::periodogram_of(ser);
  if (a.json) {
    std::printf("%s\n", nlohmann::json({{"param", a.param}, {"n", day.size()}, {"period_days", p.period_days},
                                        {"power", p.power}, {"false_alarm", p.false_alarm}})
                            .dump(1)
                            .c_str());
    return;
  }
  std::printf("%s: %zu segments, dominant period %.2f days, power %.2f, false-alarm probability %.3g\n", a.param.c_str(),
              day.size(), p.period_days, p.power, p.false_alarm);
}

}  // namespace

void register_history(CLI::App& app) {
  auto a = std::make_shared<HistoryArgs>();
  CLI::App* sub = app.add_subcommand("history", "Parameter history from the pipeline database");
  sub->footer("Example: build/bin/fgmcal history --db build/demo/work/fgmcal.db ingest");
  sub->add_option("--db", a->db, "Database file")->required();
  sub->add_option("what", a->what, "scalar, euler, ingest, residuals, periodogram (stored by the Euler service), indices, inversions (fgmcal invert --db), products (files, baseline and file version, SHA-256), applied (what each day's product applies: the daily fit or the curve, and why), failures (units that failed, with the reason and attempts) or status (each service's state, last heartbeat and last unit done)")
      ->required();
  sub->add_option("--from", a->from, "First day (YYYY-MM-DD)");
  sub->add_option("--to", a->to, "Day after the last");
  sub->add_option("--format", a->format, "table, csv or json")->capture_default_str();
  sub->callback([a] { run_history(*a); });

  auto t = std::make_shared<TrendArgs>();
  CLI::App* tr = app.add_subcommand("trend", "Linear trend of a parameter (S1, b2, u3, alpha, …)");
  tr->footer("Example: build/bin/fgmcal trend --db build/demo/work/fgmcal.db --param S1");
  tr->add_option("--db", t->db, "Database file")->required();
  tr->add_option("--param", t->param, "S1..S3, b1..b3, u1..u3, alpha, beta, gamma")->required();
  tr->add_option("--from", t->from, "First day");
  tr->add_option("--to", t->to, "Day after the last");
  tr->add_flag("--json", t->json, "JSON output");
  tr->add_option("--model", t->model, "Scalar parameters of the daily fits or of the B-spline curve (calibration.model = spline)")
      ->check(CLI::IsMember({"daily", "spline"}))
      ->capture_default_str();
  tr->callback([t] { run_trend(*t); });

  auto p = std::make_shared<TrendArgs>();
  CLI::App* pg = app.add_subcommand("periodogram", "Lomb–Scargle periodogram of an Euler angle's series");
  pg->footer("Example: build/bin/fgmcal periodogram --db build/demo/work/fgmcal.db --param alpha");
  pg->add_option("--db", p->db, "Database file")->required();
  pg->add_option("--param", p->param, "alpha, beta or gamma")->required();
  pg->add_option("--from", p->from, "First day");
  pg->add_option("--to", p->to, "Day after the last");
  pg->add_flag("--json", p->json, "JSON output");
  pg->callback([p] { run_periodogram(*p); });
}

}  // namespace fgmcal::cli
