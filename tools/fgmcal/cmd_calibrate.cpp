// `fgmcal calibrate-scalar`: the daily scalar calibration of the FGM against
// the CDSM over telemetry files, with the stability of the parameters.
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "progress.hpp"
#include "fgmcal/calib/daily.hpp"
#include "fgmcal/spline/scalar_spline.hpp"
#include "fgmcal/store/store.hpp"

namespace fgmcal::cli {
namespace {

struct CalibrateArgs {
  std::vector<std::string> telemetry;
  std::string preflight, from, to, db;
  bool time_shift = false, hk = false, temperature = false, json = false, quiet = false;
  std::string format = "table";
  double huber_k = 1.5;
  int threads = 0;
  double spline_knots_days = 0.0;  ///< > 0: also the spline fit with knots this many days apart
};

std::string day_options(const calib::ScalarOptions& o) {
  return std::to_string(o.time_shift) + std::to_string(o.hk_coupling) + std::to_string(o.temperature_terms) +
         std::to_string(o.huber_k);
}

std::optional<double> date_arg(const std::string& s) {
  if (s.empty()) return std::nullopt;
  return time::TaiTime::parse_iso_utc(s).mjd2000_utc();
}

void print_csv(const std::vector<calib::DayResult>& days, const std::string& model, bool header) {
  const std::string lead = model.empty() ? "" : model + ",";
  if (header) {
    std::printf("%sdate,usable,reason,n_used,n_rejected,n_unpaired,rms_nT,b1_nT,b2_nT,b3_nT,S1,S2,S3,u1_deg,u2_deg,u3_deg,"
                "sigma_b1_nT,sigma_b2_nT,sigma_b3_nT,sigma_S1,sigma_S2,sigma_S3,sigma_u1_deg,sigma_u2_deg,sigma_u3_deg\n",
                model.empty() ? "" : "model,");
  }
  for (const auto& r : days) {
    const auto& f = r.fit;
    if (!f.usable) {  // empty fields, never numbers, for an unusable fit
      std::printf("%s%s,false,\"%s\",%zu,%zu,%zu,,,,,,,,,,,,,,,,,,,\n", lead.c_str(), r.date.c_str(), f.reason.c_str(),
                  f.n_used, f.n_rejected, r.pairing.unpaired);
      continue;
    }
    const auto& p = f.parameters;
    const auto& e = f.sigma;
    std::printf("%s%s,true,,%zu,%zu,%zu,%.6f,%.6f,%.6f,%.6f,%.10f,%.10f,%.10f,%.8f,%.8f,%.8f,%.6f,%.6f,%.6f,%.3e,%.3e,%.3e,"
                "%.3e,%.3e,%.3e\n",
                lead.c_str(), r.date.c_str(), f.n_used, f.n_rejected, r.pairing.unpaired, f.rms_nT, p.offsets_nT[0],
                p.offsets_nT[1], p.offsets_nT[2], p.sensitivities[0], p.sensitivities[1], p.sensitivities[2],
                p.nonorthogonality_deg[0], p.nonorthogonality_deg[1], p.nonorthogonality_deg[2], e.offsets_nT[0],
                e.offsets_nT[1], e.offsets_nT[2], e.sensitivities[0], e.sensitivities[1], e.sensitivities[2],
                e.nonorthogonality_deg[0], e.nonorthogonality_deg[1], e.nonorthogonality_deg[2]);
  }
}

// Two lines a day, within 100 columns: counts and offsets, then sensitivities and
// angles; then the stability over the days.
void print_table(const std::vector<calib::DayResult>& days, const calib::ScalarOptions& o, bool time_shift) {
  std::printf("%-10s %7s %6s %6s %8s  %s\n%-10s %-37s  %s\n", "date", "used", "rej", "unpair", "rms [nT]",
              "offsets b1 b2 b3 [nT]", "", "sensitivities S1 S2 S3", "non-orthogonality u1 u2 u3 [deg]");
  for (const auto& r : days) {
    const auto& f = r.fit;
    const auto& p = f.parameters;
    if (!f.usable) {  // an unusable fit is never shown as numbers
      std::printf("%-10s %7zu %6zu %6zu %8s  %s", r.date.c_str(), f.n_used, f.n_rejected, r.pairing.unpaired, "-",
                  wrap("not usable: " + f.reason, 42, 42).c_str());
      continue;
    }
    std::printf("%-10s %7zu %6zu %6zu %8.4f  %12.4f %12.4f %12.4f\n%-10s %12.9f %12.9f %12.9f  %10.5f %10.5f %10.5f\n",
                r.date.c_str(), f.n_used, f.n_rejected, r.pairing.unpaired, f.rms_nT, p.offsets_nT[0], p.offsets_nT[1],
                p.offsets_nT[2], "", p.sensitivities[0], p.sensitivities[1], p.sensitivities[2],
                p.nonorthogonality_deg[0], p.nonorthogonality_deg[1], p.nonorthogonality_deg[2]);
    if (time_shift) std::printf("%-10s time shift %.5f ± %.5f s\n", "", p.time_shift_s, f.sigma.time_shift_s);
  }
  const nlohmann::json s = calib::stability_json(days, o);
  if (s.value("n_days", 0) >= 3) {
    std::printf("\nstability over %d usable days: mean, slope per day, std about trend\n", s["n_days"].get<int>());
    for (const char* g : {"offsets_nT", "sensitivities", "nonorthogonality_deg"}) {
      for (int i = 0; i < 3; ++i) {
        std::printf("  %s[%d]: %.7g, %.3g ± %.2g /day, %.3g\n", g, i + 1, s[g]["mean"][i].get<double>(),
                    s[g]["slope_per_day"][i].get<double>(), s[g]["slope_sigma_per_day"][i].get<double>(),
                    s[g]["std_about_trend"][i].get<double>());
      }
    }
  }
}

void run_calibrate(const CalibrateArgs& a) {
  const auxdata::Preflight pre = auxdata::Preflight::read(a.preflight);
  dataset::LoadOptions lo;
  lo.from_mjd2000 = date_arg(a.from);
  lo.to_mjd2000 = date_arg(a.to);
  lo.keep = dataset::kScalarSeries;
  lo.threads = a.threads;  // 1: decode on this thread alone
  const dataset::Dataset d = dataset::load(a.telemetry, lo);
  calib::DailyOptions o;
  o.scalar.time_shift = a.time_shift;
  o.scalar.hk_coupling = a.hk;
  o.scalar.temperature_terms = a.temperature;
  o.scalar.huber_k = a.huber_k;
  ProgressBar bar("calibrate-scalar", "days", a.quiet);
  o.progress = bar.callback();
  o.threads = a.threads;
  const auto days = calib::calibrate_days(d, pre, o, lo.from_mjd2000, lo.to_mjd2000);
  bar.finish();
  // The spline over the whole period: every pair of the days above, one problem.
  std::optional<spline::ScalarSplineResult> curve;
  std::vector<calib::DayResult> curve_days;
  if (a.spline_knots_days > 0.0 && !days.empty()) {
    const spline::PairColumns cols = spline::pair_columns(d, pre, days, o);
    spline::ScalarSplineOptions so;
    so.scalar = o.scalar;
    so.knot_spacing_days = a.spline_knots_days;
    so.threads = a.threads;
    curve = spline::calibrate_scalar_spline(cols, dataset::day_start_tai(days.front().day_mjd2000),
                                            dataset::day_start_tai(days.back().day_mjd2000 + 1.0), so);
    curve_days = spline::spline_days(*curve, cols, days);
    if (!curve->fit.usable)
      std::fprintf(stderr, "fgmcal calibrate-scalar: the spline fit is not usable: %s\n", curve->fit.reason.c_str());
  }
  if (!a.db.empty()) {
    // Reprocessing writes into the pipeline's history: one record per day, replacing earlier ones.
    store::Store s(a.db);
    const std::string hash = std::to_string(std::hash<std::string>{}(pre.to_json().dump() + day_options(o.scalar)));
    for (const auto& r : days) s.put_scalar({r.date, calib::day_json(r, o.scalar), kSoftware, hash, ""});
    // With the spline, the curve too (what `fgmcal trend --model spline` and the products read).
    if (curve) {
      nlohmann::json cj = spline::spline_json(*curve, curve_days, a.spline_knots_days);
      std::vector<std::pair<std::string, nlohmann::json>> records;
      if (curve->fit.usable)
        for (const auto& d : cj["days"]) records.emplace_back(d["date"].get<std::string>(), d);
      cj.erase("days");
      const auto date_of = [](double mjd) { return time::TaiTime::from_mjd2000_utc(mjd).iso_utc(0).substr(0, 10); };
      s.put_curve(store::Curve::scalar,
                  {date_of(days.front().day_mjd2000), date_of(days.back().day_mjd2000 + 1.0), cj, kSoftware, hash, "", 0, 0,
                   curve->fit.usable},
                  records);
    }
  }
  // No usable day: say why, and exit non-zero (after the output, which shows each day's reason).
  std::size_t usable = 0;
  std::string why;
  for (const auto& r : days) {
    usable += r.fit.usable ? 1 : 0;
    if (!r.fit.usable && why.empty()) why = r.date + ": " + r.fit.reason;
  }
  auto verdict = [&] {
    if (usable > 0) return;
    std::fprintf(stderr, "fgmcal calibrate-scalar: no usable day (%zu days with FGM data%s%s)\n", days.size(),
                 why.empty() ? "" : "; first: ", why.c_str());
    throw CLI::RuntimeError(2);
  };
  if (a.json || a.format == "json") {
    nlohmann::json j;
    j["days"] = nlohmann::json::array();
    for (const auto& r : days) j["days"].push_back(calib::day_json(r, o.scalar));
    j["stability"] = calib::stability_json(days, o.scalar);
    if (curve) {
      j["spline"] = spline::spline_json(*curve, curve_days, a.spline_knots_days);
      if (curve->fit.usable) j["spline"]["stability"] = calib::stability_json(curve_days, o.scalar);
    }
    std::printf("%s\n", j.dump(1).c_str());
    verdict();
    return;
  }
  if (a.format == "csv") {
    // With the spline, its rows follow the daily ones; the first column says which.
    print_csv(days, curve ? "daily" : "", true);
    if (curve) print_csv(curve_days, "spline", false);
    verdict();
    return;
  }
  print_table(days, o.scalar, a.time_shift);
  if (curve) {
    char fit[160];
    std::snprintf(fit, sizeof fit, "rms %.4f nT over %zu pairs", curve->fit.rms, curve->fit.n_used);
    const std::string status = curve->fit.usable ? std::string(fit) : "not usable: " + curve->fit.reason;
    std::printf("\nspline, knots %.2f days apart (%d intervals), at 12:00 UTC of each day: %s\n",
                curve->fit.grid.spacing() / 86400.0, curve->fit.grid.intervals(), status.c_str());
    if (curve->fit.usable) print_table(curve_days, o.scalar, a.time_shift);
  }
  verdict();
}

}  // namespace

void register_calibrate_scalar(CLI::App& app) {
  auto a = std::make_shared<CalibrateArgs>();
  CLI::App* sub = app.add_subcommand("calibrate-scalar", "Daily scalar calibration of the FGM against the CDSM");
  sub->footer("Example: build/bin/fgmcal calibrate-scalar --telemetry build/demo/telemetry --preflight build/demo/preflight.json --from 2023-11-20 --to 2023-11-22");
  sub->add_option("--telemetry", a->telemetry, "Packet files or folders")->required();
  sub->add_option("--preflight", a->preflight, "Pre-flight calibration file (ICD §6)")->required();
  sub->add_option("--from", a->from, "First UTC day (YYYY-MM-DD)");
  sub->add_option("--to", a->to, "Day after the last (YYYY-MM-DD)");
  sub->add_flag("--time-shift", a->time_shift, "Estimate a time shift between FGM and CDSM");
  sub->add_flag("--hk-coupling", a->hk, "Estimate the coupling to HK currents and magnetorquer dipoles");
  sub->add_flag("--temperature-terms", a->temperature, "Estimate residual linear temperature coefficients");
  sub->add_option("--huber-k", a->huber_k, "Huber threshold in robust σ")->capture_default_str();
  sub->add_flag("--json", a->json, "JSON output (the same as --format json)");
  sub->add_option("--format", a->format, "table (two lines a day, 100 columns), csv (one row a day) or json")
      ->check(CLI::IsMember({"table", "csv", "json"}))
      ->capture_default_str();
  sub->add_option("--db", a->db, "Also store the daily results in this pipeline database");
  sub->add_flag("--quiet", a->quiet, "No progress bar or progress log lines");
  sub->add_option("--spline-knots-days", a->spline_knots_days,
                  "Also fit every parameter as a cubic B-spline in time, knots about this many days apart, from all "
                  "pairs of the period in one robust problem (reported beside the daily fits)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--threads", a->threads, "Days in parallel (0: every core); the results do not depend on it")
      ->capture_default_str()
      ->check(CLI::Range(0, 256));
  sub->callback([a] { run_calibrate(*a); });
}

}  // namespace fgmcal::cli
