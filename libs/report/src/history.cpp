// The stored history as JSON (see history.hpp).
#include "fgmcal/report/history.hpp"

#include <filesystem>
#include <fstream>
#include <stdexcept>

namespace fgmcal::report {
namespace {

using nlohmann::json;

json exported(json record, std::initializer_list<const char*> estimates) {
  if (!record.value("usable", false))
    for (const char* k : estimates)
      if (record.contains(k)) record[k] = nullptr;
  return record;
}

}  // namespace

std::pair<std::string, std::string> baseline_and_file_version(const std::string& path) {
  // MSS1A_<type>_YYYYMMDDT000000_YYYYMMDDT235959_BBVV.<extension> (ICD §7)
  const std::string stem = std::filesystem::path(path).stem().string();
  const auto u = stem.rfind('_');
  const std::string v = u == std::string::npos ? "" : stem.substr(u + 1);
  if (v.size() != 4 || v.find_first_not_of("0123456789") != std::string::npos) return {"", ""};
  return {v.substr(0, 2), v.substr(2, 2)};
}

const std::vector<std::string>& history_kinds() {
  static const std::vector<std::string> k{"scalar",      "scalar_curve", "euler",    "euler_curve", "residuals",
                                          "ingest",      "inversions",   "periodogram", "indices",  "products",
                                          "applied",     "failures",     "status"};
  return k;
}

json history_json(store::Store& s, const std::string& kind, const std::string& from, const std::string& to) {
  json j = json::array();
  if (kind == "scalar" || kind == "scalar_curve") {
    // scalar_curve: the B-spline curve at 12:00 UTC of each day, in the daily records' layout.
    for (const auto& rec : kind == "scalar" ? s.scalar_days(from, to) : s.scalar_spline_days(from, to))
      j.push_back(exported(rec.record, {"rms_nT", "robust_sigma_nT", "offsets_nT", "sensitivities", "nonorthogonality_deg",
                                        "sigma", "correlation"}));
  } else if (kind == "euler" || kind == "euler_curve") {
    // euler_curve: the Euler curve at the middle of each segment, in the segments' layout.
    for (const auto& r : kind == "euler" ? s.euler_segments(from, to) : s.euler_spline_segments(from, to))
      j.push_back(exported(r.record, {"euler_deg", "sigma_arcsec", "sigma_correlated_arcsec", "correlation_time_samples",
                                      "robust_sigma_nT", "rms_fgm_nT", "external_nT"}));
  } else if (kind == "residuals") {
    for (const auto& r : s.euler_segments(from, to)) j.push_back({{"start_utc", r.start_utc}, {"residuals", r.residuals}});
  } else if (kind == "ingest") {
    for (const auto& r : s.ingest_days(from, to))
      j.push_back({{"date", r.date}, {"complete", r.complete}, {"apids", r.counts}, {"rejected", r.rejected}});
  } else if (kind == "inversions") {
    for (const auto& r : s.inversions(from, to)) {
      j.push_back({{"name", r.name}, {"period_start", r.period_start}, {"period_end", r.period_end},
                   {"euler_deg", r.euler_deg}, {"sigma_arcsec", r.sigma_arcsec}, {"converged", r.converged},
                   {"iterations", r.iterations}, {"n_values", r.n_values}, {"shc_file", r.shc_file},
                   {"software_version", r.software_version}, {"computed_utc", r.computed_utc}});
    }
  } else if (kind == "periodogram") {
    for (const auto& p : s.periodograms()) {
      j.push_back({{"param", p.param}, {"n", p.n}, {"period_days", p.period_days}, {"power", p.power},
                   {"false_alarm", p.false_alarm}, {"computed_utc", p.computed_utc}});
    }
  } else if (kind == "indices") {
    for (const auto& f : s.index_files())
      j.push_back({{"path", f.path}, {"format", f.format}, {"values", f.values}, {"problems", f.problems}, {"checked_utc", f.checked_utc}});
  } else if (kind == "products") {
    for (const auto& p : s.products(from, to)) {
      json files = p.files;
      for (auto& f : files)
        if (f.contains("path")) f["name"] = std::filesystem::path(f.at("path").get<std::string>()).filename().string();
      const auto [bb, vv] = baseline_and_file_version(p.path);
      j.push_back({{"date", p.date}, {"baseline", bb}, {"file_version", vv}, {"calibration_version", p.calibration_version},
                   {"rows", p.rows}, {"path", p.path}, {"sha256", p.sha256}, {"files", files}, {"written_utc", p.written_utc}});
    }
  } else if (kind == "applied") {
    // What each day's product applies, from its calibration product (ICD §7.4): the scalar
    // calibration's source and reason, the Euler angles' parts of the day with theirs.
    for (const auto& p : s.products(from, to)) {
      json row = {{"date", p.date}};
      std::string path;
      for (const auto& f : p.files)
        if (f.value("kind", "") == "calibration_json") path = f.value("path", "");
      std::ifstream in(path);
      json cal = json::parse(in, nullptr, false);
      if (path.empty() || !in || cal.is_discarded() || !cal.contains("scalar") || !cal.contains("euler")) {
        row["unreadable"] = (path.empty() ? std::string("no calibration product recorded") : path + ": cannot be read");
        j.push_back(row);
        continue;
      }
      const json& sc = cal["scalar"];
      row["scalar"] = {{"model", sc.value("model", "")},
                       {"source", sc.contains("rule") ? sc["rule"].value("source", "") : ""},
                       {"why", sc.contains("rule") ? sc["rule"].value("why", "") : ""},
                       {"curve_revision", sc.value("curve_revision", json())}};
      row["euler"] = {{"model", cal["euler"].value("model", "")},
                      {"curve_revision", cal["euler"].value("curve_revision", json())},
                      {"spans", cal["euler"].value("rule", json::array())}};
      j.push_back(row);
    }
  } else if (kind == "failures") {
    for (const auto& f : s.failures()) {
      j.push_back({{"kind", f.kind}, {"unit", f.unit}, {"attempts", f.attempts}, {"first_utc", f.first_utc},
                   {"last_utc", f.last_utc}, {"reason", f.reason}});
    }
  } else if (kind == "status") {
    for (const auto& st : s.service_status()) {
      j.push_back({{"service", st.service}, {"state", st.state}, {"host", st.host}, {"pid", st.pid},
                   {"started_utc", st.started_utc}, {"heartbeat_utc", st.heartbeat_utc},
                   {"last_unit_kind", st.last_unit_kind}, {"last_unit", st.last_unit}, {"last_unit_utc", st.last_unit_utc},
                   {"units_done", st.units_done}, {"units_failed", st.units_failed}, {"interval_s", st.interval_s}});
    }
  } else {
    std::string all;
    for (const auto& k : history_kinds()) all += (all.empty() ? "" : ", ") + k;
    throw std::invalid_argument("unknown history '" + kind + "': " + all);
  }
  return j;
}

}  // namespace fgmcal::report
