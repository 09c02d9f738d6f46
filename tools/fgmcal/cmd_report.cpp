// `fgmcal report`: the calibration report of the stored history (figures of the
// source paper drawn by gnuplot, tables, report.html / report.pdf / report.json).
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>

#include "commands.hpp"
#include "fgmcal/report/report.hpp"

namespace fgmcal::cli {
namespace {

struct ReportArgs {
  std::string db, out, from, to, gnuplot = "gnuplot", model = "daily";
  bool no_pdf = false;
};

void run_report(const ReportArgs& a) {
  store::Store s(a.db, store::Store::Mode::read_only);
  report::ReportOptions o;
  o.from = a.from;
  o.to = a.to;
  o.pdf = !a.no_pdf;
  o.gnuplot = a.gnuplot;
  o.model = a.model;
  report::ReportResult r;
  try {
    r = report::write_report(s, a.out, o);
  } catch (const report::NoData& e) {
    std::fprintf(stderr, "fgmcal report: nothing to report: %s; nothing written\n", e.what());
    std::exit(2);
  }
  for (const auto& w : r.warnings) std::fprintf(stderr, "fgmcal report: gnuplot: %s\n", w.c_str());
  for (const auto& n : r.notes) std::printf("not shown: %s\n", n.c_str());
  std::printf("report: %s (%zu figure files%s)\n", std::filesystem::absolute(r.html).c_str(), r.figures.size(),
              r.pdf.empty() ? "" : ", report.pdf");
}

}  // namespace

void register_report(CLI::App& app) {
  auto a = std::make_shared<ReportArgs>();
  CLI::App* sub = app.add_subcommand("report", "Calibration report (figures and tables of the source paper) from the history");
  sub->add_option("--db", a->db, "Pipeline database (read only)")->required()->check(CLI::ExistingFile);
  sub->add_option("--out", a->out, "Folder of the report (created)")->required();
  sub->add_option("--from", a->from, "First UTC day (YYYY-MM-DD)");
  sub->add_option("--to", a->to, "Day after the last (YYYY-MM-DD, exclusive)");
  sub->add_flag("--no-pdf", a->no_pdf, "Do not write report.pdf");
  sub->add_option("--model", a->model, "Scalar parameters of the daily fits or of the B-spline curve (calibration.model = spline)")
      ->check(CLI::IsMember({"daily", "spline"}))
      ->capture_default_str();
  sub->add_option("--gnuplot", a->gnuplot, "gnuplot executable")->capture_default_str();
  sub->footer("Example: build/bin/fgmcal report --db build/demo/work/fgmcal.db --out /tmp/report");
  sub->callback([a] { run_report(*a); });
}

}  // namespace fgmcal::cli
