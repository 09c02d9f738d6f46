// `fgmcal estimate-euler`: Euler angles FGM ← star tracker per segment
// against a reference model, with selection, validation and periodicity.
#include <cstdio>
#include <fstream>
#include <map>
#include <mutex>
#include <memory>
#include <optional>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "progress.hpp"
#include "fgmcal/euler/run.hpp"
#include "fgmcal/pipeline/euler.hpp"
#include "fgmcal/spline/euler_spline.hpp"
#include "fgmcal/store/store.hpp"

namespace fgmcal::cli {
namespace {

struct EulerArgs {
  std::vector<std::string> telemetry;
  std::string preflight, indices, scalar, from, to, db;
  std::string models = "CHAOS-7.18_core.shc,CHAOS-7_static.shc";
  int nmax = 60, threads = 0;
  double segment_days = 1.0;
  double spline_knots_days = 0.0;  ///< > 0: also the angles as B-splines with knots this many days apart
  std::string select = "night", external = "none";
  std::string format = "table";
  bool json = false, quiet = false;
  // Overrides of the preset's thresholds.
  std::optional<double> kp_max, dst_abs_max, ddst_dt_abs_max, imf_by_abs_max, mlat_abs_max, sza_min;
  std::vector<double> mlt_window;
};

void run_euler(const EulerArgs& a) {
  const auxdata::Preflight pre = auxdata::Preflight::read(a.preflight);
  auxdata::GeomagneticIndices idx;
  for (const auto& r : idx.add_folder(a.indices)) {
    for (const auto& p : r.problems) std::fprintf(stderr, "fgmcal: warning: %s\n", p.c_str());
  }
  std::vector<std::string> paths;
  for (const auto& m : split_commas(a.models)) paths.push_back(resolve_model(m));
  const geomag::FieldModel model = geomag::FieldModel::load(paths);
  dataset::LoadOptions lo;
  if (!a.from.empty()) lo.from_mjd2000 = time::TaiTime::parse_iso_utc(a.from).mjd2000_utc();
  if (!a.to.empty()) lo.to_mjd2000 = time::TaiTime::parse_iso_utc(a.to).mjd2000_utc();
  lo.threads = a.threads;  // 1: decode on this thread alone
  const dataset::Dataset d = dataset::load(a.telemetry, lo);
  euler::ScalarByDay scalar;
  if (!a.scalar.empty()) {
    std::ifstream in(a.scalar);
    if (!in) throw std::runtime_error(a.scalar + ": cannot open scalar calibration file");
    scalar = calib::parameters_by_day(nlohmann::json::parse(in));
  } else {
    ProgressBar bar("calibrate-scalar", "days", a.quiet);
    calib::DailyOptions daily;
    daily.progress = bar.callback();
    daily.threads = a.threads;
    scalar = calib::parameters_by_day(calib::calibrate_days(d, pre, daily, lo.from_mjd2000, lo.to_mjd2000));
  }
  euler::RunOptions o;
  o.segment_days = a.segment_days;
  o.selection = euler::Selection::preset(a.select);
  o.selection_name = a.select;
  if (a.kp_max) {
    o.selection.kp_max = a.kp_max;
    o.selection.kp_strict = false;  // an explicit Kp threshold is inclusive, as the paper's joint-inversion Kp ≤ 2
  }
  if (a.dst_abs_max) o.selection.dst_abs_max_nT = a.dst_abs_max;
  if (a.ddst_dt_abs_max) o.selection.ddst_dt_abs_max_nT_per_h = a.ddst_dt_abs_max;
  if (a.imf_by_abs_max) o.selection.imf_by_abs_max_nT = a.imf_by_abs_max;
  if (a.mlat_abs_max) o.selection.abs_mlat_max_deg = a.mlat_abs_max;
  if (a.sza_min) o.selection.sza_min_deg = a.sza_min;
  if (!a.mlt_window.empty()) {
    if (a.mlt_window.size() != 2) throw std::invalid_argument("--mlt-window takes two hours, e.g. 21,3");
    o.selection.mlt_window_h = std::array<double, 2>{a.mlt_window[0], a.mlt_window[1]};
  }
  if (a.kp_max || a.dst_abs_max || a.ddst_dt_abs_max || a.imf_by_abs_max ||
      a.mlat_abs_max || a.sza_min || !a.mlt_window.empty()) {
    o.selection_name = a.select + "+custom";
  }
  if (a.external != "none" && a.external != "dst") throw std::invalid_argument("--external must be none or dst");
  o.euler.external_dst = a.external == "dst";
  o.geometry.model_nmax = a.nmax;
  o.from_mjd2000 = lo.from_mjd2000;
  o.to_mjd2000 = lo.to_mjd2000;
  ProgressBar bar("estimate-euler", "segments", a.quiet);
  o.progress = bar.callback();
  o.threads = a.threads;
  // With the spline: each segment's selected samples, kept in columns, joined in time order after the run.
  std::map<double, spline::EulerColumns> per_segment;
  std::mutex collect;
  if (a.spline_knots_days > 0.0) {
    o.on_samples = [&](double start, const std::vector<euler::VectorSample>& s) {
      spline::EulerColumns c(o.euler.external_dst, o.euler.q1_induction);
      c.append_selected(s);
      std::lock_guard<std::mutex> lock(collect);
      per_segment.emplace(start, std::move(c));
    };
  }
  nlohmann::json j = euler::run(d, scalar, pre, model, idx, o);
  bar.finish();
  if (a.spline_knots_days > 0.0 && !j["segments"].empty()) {
    spline::EulerColumns all(o.euler.external_dst, o.euler.q1_induction);
    for (auto& [start, c] : per_segment) all.append(c);
    per_segment.clear();
    std::vector<std::array<double, 2>> segs;
    for (const auto& g : j["segments"]) {
      segs.push_back({time::TaiTime::parse_iso_utc(g["start_utc"].get<std::string>()).mjd2000_utc(),
                      time::TaiTime::parse_iso_utc(g["end_utc"].get<std::string>()).mjd2000_utc()});
    }
    spline::EulerSplineOptions so;
    so.euler = o.euler;
    so.knot_spacing_days = a.spline_knots_days;
    so.threads = a.threads;
    const double t0 = time::TaiTime::from_mjd2000_utc(segs.front()[0]).seconds_since_1958();
    const double t1 = time::TaiTime::from_mjd2000_utc(segs.back()[1]).seconds_since_1958();
    const spline::EulerSplineResult curve = spline::estimate_euler_spline(all, t0, t1, so);
    if (!curve.fit.usable)
      std::fprintf(stderr, "fgmcal estimate-euler: the spline fit is not usable: %s\n", curve.fit.reason.c_str());
    j["spline"] = spline::euler_spline_json(curve, segs, a.spline_knots_days);
  }
  if (!a.db.empty()) {
    store::Store s(a.db);
    const std::string hash = std::to_string(std::hash<std::string>{}(o.selection_name + a.external + a.models +
                                                                      std::to_string(a.segment_days)));
    for (const auto& seg : j["segments"]) {
      s.put_euler({seg["start_utc"], seg["end_utc"], seg, seg.value("residuals", nlohmann::json::object()),
                   kSoftware, hash, ""});
    }
    pipeline::store_periodograms(s);  // as the Euler service stores them
    // With the spline, the curve too, with its records at the segments' middles.
    if (j.contains("spline")) {
      nlohmann::json cj = j["spline"];
      std::vector<std::pair<std::string, nlohmann::json>> records;
      if (cj.value("usable", false))
        for (const auto& g : cj["segments"]) records.emplace_back(g["start_utc"].get<std::string>(), g);
      cj.erase("segments");
      const auto& segs = j["segments"];
      s.put_curve(store::Curve::euler,
                  {segs.front()["start_utc"].get<std::string>().substr(0, 10),
                   segs.back()["end_utc"].get<std::string>().substr(0, 10), cj, kSoftware, hash, "", 0, 0,
                   cj.value("usable", false)},
                  records);
    }
  }
  // No usable segment: say why, and exit non-zero (after the output, which shows each segment's reason).
  std::size_t usable = 0;
  std::string why;
  for (const auto& s : j["segments"]) {
    usable += s["usable"].get<bool>() ? 1 : 0;
    if (!s["usable"].get<bool>() && why.empty())
      why = s["start_utc"].get<std::string>() + ": " + s.value("reason", std::string("not usable"));
  }
  auto verdict = [&] {
    if (usable > 0) return;
    std::fprintf(stderr, "fgmcal estimate-euler: no usable segment (%zu segments%s%s)\n", j["segments"].size(),
                 why.empty() ? "" : "; first: ", why.c_str());
    throw CLI::RuntimeError(2);
  };
  if (a.json || a.format == "json") {
    std::printf("%s\n", j.dump(1).c_str());
    verdict();
    return;
  }
  if (a.format == "csv") {
    // σ: with the along-track correlation of the residuals; the formal σ (independent residuals) after the MLT.
    const bool with_spline = j.contains("spline");
    std::printf("%sstart_utc,end_utc,usable,reason,n_used,n_rejected,alpha_deg,beta_deg,gamma_deg,sigma_alpha_arcsec,"
                "sigma_beta_arcsec,sigma_gamma_arcsec,ascending_node_mlt_h,formal_sigma_alpha_arcsec,"
                "formal_sigma_beta_arcsec,formal_sigma_gamma_arcsec\n",
                with_spline ? "model," : "");
    for (const auto& g : j["segments"]) {
      if (with_spline) std::printf("segment,");
      const std::string a0 = g["start_utc"], a1 = g["end_utc"];
      if (!g["usable"].get<bool>()) {  // empty fields, never numbers, for an unusable segment
        std::printf("%s,%s,false,\"%s\",%zu,%zu,,,,,,,,,,\n", a0.c_str(), a1.c_str(), g.value("reason", std::string()).c_str(),
                    g["n_used"].get<std::size_t>(), g["n_rejected"].get<std::size_t>());
        continue;
      }
      std::printf("%s,%s,true,,%zu,%zu,%.9f,%.9f,%.9f,%.4f,%.4f,%.4f,%s,%.4f,%.4f,%.4f\n", a0.c_str(), a1.c_str(),
                  g["n_used"].get<std::size_t>(), g["n_rejected"].get<std::size_t>(), g["euler_deg"][0].get<double>(),
                  g["euler_deg"][1].get<double>(), g["euler_deg"][2].get<double>(),
                  g["sigma_correlated_arcsec"][0].get<double>(), g["sigma_correlated_arcsec"][1].get<double>(),
                  g["sigma_correlated_arcsec"][2].get<double>(),
                  g["ascending_node_mlt_h"].is_null() ? "" : std::to_string(g["ascending_node_mlt_h"].get<double>()).c_str(),
                  g["sigma_arcsec"][0].get<double>(), g["sigma_arcsec"][1].get<double>(), g["sigma_arcsec"][2].get<double>());
    }
    // The spline at the middle of each segment (no counts of its own: the fit uses every segment's samples).
    if (with_spline) {
      for (const auto& g : j["spline"]["segments"]) {
        const std::string a0 = g["start_utc"], a1 = g["end_utc"];
        if (!g["usable"].get<bool>()) {
          std::printf("spline,%s,%s,false,\"%s\",,,,,,,,,,,,\n", a0.c_str(), a1.c_str(),
                      g.value("reason", std::string()).c_str());
          continue;
        }
        std::printf("spline,%s,%s,true,,,,%.9f,%.9f,%.9f,%.4f,%.4f,%.4f,,%.4f,%.4f,%.4f\n", a0.c_str(), a1.c_str(),
                    g["euler_deg"][0].get<double>(), g["euler_deg"][1].get<double>(), g["euler_deg"][2].get<double>(),
                    g["sigma_correlated_arcsec"][0].get<double>(), g["sigma_correlated_arcsec"][1].get<double>(),
                    g["sigma_correlated_arcsec"][2].get<double>(), g["sigma_arcsec"][0].get<double>(),
                    g["sigma_arcsec"][1].get<double>(), g["sigma_arcsec"][2].get<double>());
      }
    }
    verdict();
    return;
  }
  // One line a segment, within 100 columns (the segment's end is in the CSV and JSON).
  std::printf("%-16s %6s %6s %11s %11s %11s %5s %5s %5s %5s\n", "segment (UTC)", "used", "rej", "alpha [deg]",
              "beta [deg]", "gamma [deg]", "sa\"", "sb\"", "sg\"", "MLT h");
  for (const auto& g : j["segments"]) {
    std::string start = g["start_utc"].get<std::string>().substr(0, 16);
    if (start.size() > 10) start[10] = ' ';
    if (!g["usable"].get<bool>()) {  // an unusable estimate is never shown as numbers
      std::printf("%-16s %6zu %6zu  %s", start.c_str(), g["n_used"].get<std::size_t>(), g["n_rejected"].get<std::size_t>(),
                  wrap("not usable: " + g.value("reason", std::string()), 32, 32).c_str());
      continue;
    }
    char mlt[16] = "    -";  // no ascending equator crossing in the segment
    if (g["ascending_node_mlt_h"].is_number()) std::snprintf(mlt, sizeof mlt, "%5.2f", g["ascending_node_mlt_h"].get<double>());
    std::printf("%-16s %6zu %6zu %11.7f %11.7f %11.7f %5.2f %5.2f %5.2f %s\n", start.c_str(),
                g["n_used"].get<std::size_t>(), g["n_rejected"].get<std::size_t>(), g["euler_deg"][0].get<double>(),
                g["euler_deg"][1].get<double>(), g["euler_deg"][2].get<double>(),
                g["sigma_correlated_arcsec"][0].get<double>(), g["sigma_correlated_arcsec"][1].get<double>(),
                g["sigma_correlated_arcsec"][2].get<double>(), mlt);
  }
  verdict();
  std::printf("mean of %zu usable segments: %.7f %.7f %.7f deg", usable, j["mean_euler_deg"][0].get<double>(),
              j["mean_euler_deg"][1].get<double>(), j["mean_euler_deg"][2].get<double>());
  if (j["scatter_arcsec"].is_array()) {
    std::printf(", scatter %.2f %.2f %.2f arcsec", j["scatter_arcsec"][0].get<double>(),
                j["scatter_arcsec"][1].get<double>(), j["scatter_arcsec"][2].get<double>());
  }
  std::printf("\n");
  for (const char* c : {"N", "E", "C", "F"}) {
    const auto& m = j["residuals"]["model"][c];
    std::printf("residual vs model %s: n %zu, mean %.3f, std %.3f, rms %.3f nT\n", c, m["n"].get<std::size_t>(),
                m["mean"].get<double>(), m["std"].get<double>(), m["rms"].get<double>());
  }
  if (!j.contains("spline")) return;
  const auto& sp = j["spline"];
  if (!sp["usable"].get<bool>()) {
    std::printf("\nspline: not usable: %s\n", sp.value("reason", std::string()).c_str());
    return;
  }
  std::printf("\nspline, knots %.2f days apart (%d intervals), %zu samples, rms %.3f nT, tau %.1f samples; "
              "at the middle of each segment:\n",
              sp["knot_spacing_days"].get<double>(), sp["intervals"].get<int>(), sp["n_used"].get<std::size_t>(),
              sp["rms"].get<double>(), sp["correlation_time_samples"].get<double>());
  std::printf("%-16s %11s %11s %11s %5s %5s %5s\n", "segment (UTC)", "alpha [deg]", "beta [deg]", "gamma [deg]", "sa\"",
              "sb\"", "sg\"");
  for (const auto& g : sp["segments"]) {
    std::string start = g["start_utc"].get<std::string>().substr(0, 16);
    if (start.size() > 10) start[10] = ' ';
    std::printf("%-16s %11.7f %11.7f %11.7f %5.2f %5.2f %5.2f\n", start.c_str(), g["euler_deg"][0].get<double>(),
                g["euler_deg"][1].get<double>(), g["euler_deg"][2].get<double>(),
                g["sigma_correlated_arcsec"][0].get<double>(), g["sigma_correlated_arcsec"][1].get<double>(),
                g["sigma_correlated_arcsec"][2].get<double>());
  }
}

}  // namespace

void register_estimate_euler(CLI::App& app) {
  auto a = std::make_shared<EulerArgs>();
  CLI::App* sub = app.add_subcommand("estimate-euler", "Euler angles FGM ← star tracker against a reference model");
  sub->footer("Example: build/bin/fgmcal estimate-euler --telemetry build/demo/telemetry --preflight build/demo/preflight.json --indices build/demo/indices --external dst");
  sub->add_option("--telemetry", a->telemetry, "Packet files or folders")->required();
  sub->add_option("--preflight", a->preflight, "Pre-flight calibration file")->required();
  sub->add_option("--indices", a->indices, "Folder of Kp, Dst and OMNI2 files")->required();
  sub->add_option("--model", a->models, "Reference model files, comma-separated")->capture_default_str();
  sub->add_option("--nmax", a->nmax, "Highest degree of the reference model")->capture_default_str();
  sub->add_option("--segment-days", a->segment_days, "Segment length [days]; 0: the whole period")->capture_default_str();
  sub->add_option("--select", a->select, "Data selection: paper, night or none")->capture_default_str();
  sub->add_option("--external", a->external, "External field co-estimated: none or dst")->capture_default_str();
  sub->add_option("--spline-knots-days", a->spline_knots_days,
                  "Also fit the angles (and the external terms) as cubic B-splines in time, knots about this many "
                  "days apart, from the selected samples of every segment in one robust problem")
      ->check(CLI::PositiveNumber);
  sub->add_option("--scalar", a->scalar, "JSON of fgmcal calibrate-scalar (else it is run first)");
  sub->add_option("--kp-max", a->kp_max, "Kp ≤ this (overrides the preset)");
  sub->add_option("--dst-abs-max", a->dst_abs_max, "|Dst| < this [nT]");
  sub->add_option("--ddst-dt-abs-max", a->ddst_dt_abs_max, "|dDst/dt| < this [nT/h]");
  sub->add_option("--imf-by-abs-max", a->imf_by_abs_max, "|IMF By| < this [nT]");
  sub->add_option("--mlt-window", a->mlt_window, "MLT window from,to [h] (may wrap midnight)")->delimiter(',');
  sub->add_option("--mlat-abs-max", a->mlat_abs_max, "|dipole latitude| ≤ this [deg]");
  sub->add_option("--sza-min", a->sza_min, "Solar zenith angle ≥ this [deg]");
  sub->add_option("--from", a->from, "First UTC day");
  sub->add_option("--to", a->to, "Day after the last");
  sub->add_flag("--json", a->json, "JSON output (the same as --format json)");
  sub->add_option("--format", a->format, "table (one line a segment, 100 columns), csv (one row a segment) or json")
      ->check(CLI::IsMember({"table", "csv", "json"}))
      ->capture_default_str();
  sub->add_option("--db", a->db, "Also store the segments in this pipeline database");
  sub->add_flag("--quiet", a->quiet, "No progress bar or progress log lines");
  sub->add_option("--threads", a->threads, "Days and segments in parallel (0: every core); the results do not depend on it")
      ->capture_default_str()
      ->check(CLI::Range(0, 256));
  sub->callback([a] { run_euler(*a); });
}

}  // namespace fgmcal::cli
