// `fgmcal verdict`: how close a pipeline run on simulated data came to the
// simulation's truth (truth.json of `fgmcal simulate`): per scalar parameter
// the worst error over the days, per Euler angle the worst error against the
// reported σ, the link faults the reader found against those injected, and
// where the products, the report and the dashboard are. Exits 1 when a result misses its tolerance.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>

#include "commands.hpp"
#include "fgmcal/calib/daily.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/euler/run.hpp"
#include "fgmcal/store/store.hpp"

namespace fgmcal::cli {
namespace {

struct VerdictArgs {
  std::string db, truth, report, dashboard;
};

// Tolerances of the verdict: a few σ of a day's fit at 1 Hz (docs/calibration.md); a result
// beyond them is reported as a miss.
constexpr double kOffsetTolNt = 0.1, kSensitivityTolPpm = 5.0, kAngleTolDeg = 1e-3, kEulerTolSigma = 5.0;

int run_verdict(const VerdictArgs& a) {
  std::ifstream in(a.truth);
  if (!in) throw std::runtime_error(a.truth + ": cannot open the simulation's truth");
  const nlohmann::json truth = nlohmann::json::parse(in);
  store::Store s(a.db, store::Store::Mode::read_only);
  std::map<std::string, nlohmann::json> by_date;
  for (const auto& d : truth.at("per_day")) by_date[d.at("date").get<std::string>()] = d;
  // The truth of another run (other days) is said to be so, not measured against as misses.
  {
    std::set<std::string> run_days, truth_days;
    for (const auto& d : s.ingest_days()) run_days.insert(d.date);
    for (const auto& [date, d] : by_date) truth_days.insert(date);
    if (run_days != truth_days) {
      const auto span = [](const std::set<std::string>& v) {
        return v.empty() ? std::string("no days") : *v.begin() + " to " + *v.rbegin() + " (" + std::to_string(v.size()) + " days)";
      };
      std::fprintf(stderr,
                   "fgmcal verdict: %s is not this run's truth: it simulates %s, the database %s holds %s; nothing measured\n",
                   a.truth.c_str(), span(truth_days).c_str(), a.db.c_str(), span(run_days).c_str());
      return 2;
    }
  }
  bool ok = true;

  auto miss = [&](bool bad) {
    ok = ok && !bad;
    return bad ? "  MISS" : "";
  };
  std::printf("verdict against the simulation's truth (%s)\n", a.truth.c_str());

  // Scalar parameters: worst |estimate − truth| over the usable days.
  auto scalar_verdict = [&](const std::vector<store::ScalarRecord>& records, const char* what) {
    std::array<double, 3> wb{}, ws{}, wu{}, sb{}, ss{}, su{};
    int usable = 0, unusable = 0;
    for (const auto& rec : records) {
      const calib::DayRecord r = calib::read_day_record(rec.record);
      const auto t = by_date.find(r.date);
      if (t == by_date.end()) continue;
      if (!r.usable) {
        ++unusable;
        continue;
      }
      ++usable;
      for (int k = 0; k < 3; ++k) {
        const double eb = std::abs(r.parameters.offsets_nT[k] - t->second.at("offsets_nT")[k].get<double>());
        const double es = std::abs(r.parameters.sensitivities[k] - t->second.at("sensitivities")[k].get<double>()) * 1e6;
        const double eu = std::abs(r.parameters.nonorthogonality_deg[k] - t->second.at("nonorthogonality_deg")[k].get<double>());
        if (eb > wb[k]) wb[k] = eb, sb[k] = r.sigma.offsets_nT[k];
        if (es > ws[k]) ws[k] = es, ss[k] = r.sigma.sensitivities[k] * 1e6;
        if (eu > wu[k]) wu[k] = eu, su[k] = r.sigma.nonorthogonality_deg[k];
      }
    }
    std::printf("  %s, %d usable days (%d not usable); worst error (σ that day):\n", what, usable,
                unusable);
    std::printf("    offsets b1 b2 b3             %8.4f %8.4f %8.4f nT    (σ %.4f %.4f %.4f)%s\n", wb[0], wb[1], wb[2], sb[0],
                sb[1], sb[2], miss(std::max({wb[0], wb[1], wb[2]}) > kOffsetTolNt || usable == 0));
    std::printf("    sensitivities S1 S2 S3       %8.3f %8.3f %8.3f ppm   (σ %.3f %.3f %.3f)%s\n", ws[0], ws[1], ws[2], ss[0],
                ss[1], ss[2], miss(std::max({ws[0], ws[1], ws[2]}) > kSensitivityTolPpm));
    std::printf("    non-orthogonality u1 u2 u3   %8.6f %8.6f %8.6f deg   (σ %.6f %.6f %.6f)%s\n", wu[0], wu[1], wu[2], su[0],
                su[1], su[2], miss(std::max({wu[0], wu[1], wu[2]}) > kAngleTolDeg));
  };

  // Euler angles: worst error in arcseconds and in units of the reported σ.
  const auto e_true = truth.at("euler_deg").get<std::array<double, 3>>();
  auto euler_verdict = [&](const std::vector<store::EulerRecord>& records, const char* what) {
    std::array<double, 3> we{}, wz{};
    int segs = 0, bad_segs = 0;
    std::string reasons;
    for (const auto& rec : records) {
      const euler::SegmentSummary g = euler::read_segment_record(rec.record);
      if (!g.usable) {
        ++bad_segs;
        reasons += (reasons.empty() ? "" : "; ") + g.start_utc.substr(0, 10) + ": " + g.reason;
        continue;
      }
      ++segs;
      for (int k = 0; k < 3; ++k) {
        const double e = std::abs(g.euler_deg[k] - e_true[k]) * 3600.0;
        we[k] = std::max(we[k], e);
        // Against the σ with the along-track correlation (the honest one; the formal σ for older records).
        if (g.sigma_correlated_arcsec[k] > 0) wz[k] = std::max(wz[k], e / g.sigma_correlated_arcsec[k]);
      }
    }
    std::printf("  %s, %d usable segments (%d not usable); worst error:\n", what, segs, bad_segs);
    std::printf("    alpha beta gamma             %8.3f %8.3f %8.3f arcsec (%.1f %.1f %.1f × the σ)%s\n", we[0], we[1],
                we[2], wz[0], wz[1], wz[2], miss(std::max({wz[0], wz[1], wz[2]}) > kEulerTolSigma || segs == 0));
    if (!reasons.empty()) std::printf("    %s", wrap("not usable: " + reasons, 4, 6).c_str());
  };
  scalar_verdict(s.scalar_days(), "scalar calibration, daily fits");
  euler_verdict(s.euler_segments(), "Euler angles per segment");
  // calibration.model = spline: the curves (which the products apply where the rule of docs/calibration.md finds them
  // at least as precise as the day's own fit), at 12:00 UTC and at the segments' middles.
  if (const auto sd = s.scalar_spline_days(); !sd.empty()) scalar_verdict(sd, "scalar calibration, B-spline curve");
  if (const auto es = s.euler_spline_segments(); !es.empty()) euler_verdict(es, "Euler angles, B-spline curve");

  // Link faults: injected (truth) against found (the reader's counts in the ingest history).
  long crc = 0, non_finite = 0, dup = 0;
  for (const auto& d : s.ingest_days()) {
    for (const char* r : {"crc", "length", "version", "apid", "truncated"}) crc += d.rejected.value(r, 0L);
    non_finite += d.rejected.value("non_finite", 0L);
    for (const auto& [apid, c] : d.counts.items()) dup += c.value("duplicates", 0L);
  }
  long inj_corrupt = 0, inj_nan = 0, inj_dup = 0;
  const auto& fc = truth.at("fault_counts");
  auto sum = [&](const char* k) {
    long n = 0;
    if (fc.contains(k))
      for (const auto& [apid, v] : fc.at(k).items()) n += v.get<long>();
    return n;
  };
  inj_corrupt = sum("corrupt");
  inj_nan = sum("nan");
  inj_dup = sum("duplicate");
  std::printf("  link faults, injected -> found by the reader:\n");
  std::printf("    corrupted packets %4ld -> %4ld rejected (CRC, length, version, APID, truncated)%s\n", inj_corrupt, crc,
              miss(crc < inj_corrupt));
  std::printf("    duplicated packets %3ld -> %4ld dropped as duplicates%s\n", inj_dup, dup, miss(dup != inj_dup));
  std::printf("    NaN samples        %3ld -> %4ld rejected as non-finite%s\n", inj_nan, non_finite, miss(non_finite != inj_nan));

  namespace fs = std::filesystem;
  const auto near = [](const fs::path& p) { return cli::near(p.string()); };
  const auto prods = s.products();
  if (!prods.empty()) {
    std::printf("  products: %zu days (ICD 7 CDF, docs/products.md) in\n    %s\n", prods.size(),
                near(fs::path(prods.front().path).parent_path()).c_str());
  } else {
    std::printf("  products: none written%s\n", miss(true));
  }
  if (!a.report.empty()) {
    const bool there = std::filesystem::exists(a.report);
    std::printf("  report: %s%s\n", near(a.report).c_str(),
                there ? "" : " (missing)");
    ok = ok && there;
  }
  // The dashboard runs while the services run; afterwards it is started on the database.
  std::printf("  dashboard: http://127.0.0.1:8600/ after\n    %s --db %s\n",
              near(fs::canonical("/proc/self/exe").parent_path() / "fgmcal-web").c_str(), near(a.db).c_str());
  if (!a.dashboard.empty()) std::printf("    screenshot of this run: %s\n", near(a.dashboard).c_str());
  std::printf("  %s\n", ok ? "every result within its tolerance" : "some results miss their tolerance (MISS above)");
  return ok ? 0 : 1;
}

}  // namespace

void register_verdict(CLI::App& app) {
  auto a = std::make_shared<VerdictArgs>();
  CLI::App* sub = app.add_subcommand("verdict", "How close a pipeline run on simulated data came to the simulation's truth");
  sub->add_option("--db", a->db, "Pipeline database")->required()->check(CLI::ExistingFile);
  sub->add_option("--truth", a->truth, "truth.json written by fgmcal simulate")->required()->check(CLI::ExistingFile);
  sub->add_option("--report", a->report, "The run's report.html (fgmcal report), to say where it is");
  sub->add_option("--dashboard", a->dashboard, "A screenshot of the run's dashboard, to say where it is");
  sub->footer("Example: build/bin/fgmcal verdict --db build/demo/work/fgmcal.db --truth build/demo/truth.json");
  sub->callback([a] {
    if (const int rc = run_verdict(*a); rc != 0) throw CLI::RuntimeError(rc);
  });
}

}  // namespace fgmcal::cli
