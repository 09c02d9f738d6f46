// `fgmcal report` on a stored history: a simulated eight days (0.2 Hz),
// calibrated and with Euler segments stored by `fgmcal calibrate-scalar --db`
// and `fgmcal estimate-euler --db`. Every figure file is a valid PNG or SVG of
// the size asked for, the PDF has a page a figure, gnuplot gave no warning,
// and the tables' numbers are those of `fgmcal trend` and `fgmcal periodogram`.
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "../support/files.hpp"
#include "../support/process.hpp"
#include "../support/sim.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

using fgmcal::test::read_file;

std::uint32_t be32(const std::string& s, std::size_t at) {
  return (std::uint32_t(std::uint8_t(s[at])) << 24) | (std::uint32_t(std::uint8_t(s[at + 1])) << 16) |
         (std::uint32_t(std::uint8_t(s[at + 2])) << 8) | std::uint32_t(std::uint8_t(s[at + 3]));
}

class Report : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    json sc;
    sc["swarm"] = {{"enabled", false}};
    dir_ = fgmcal::test::run_sim("report", 8, 0.2, 21, sc);
    bin_ = std::string(FGMCAL_BIN_DIR) + "/fgmcal";
    db_ = (dir_ / "fgmcal.db").string();
    const std::string args = " --telemetry " + (dir_ / "telemetry").string() + " --preflight " + (dir_ / "preflight.json").string();
    setup_ = fgmcal::test::run_command(bin_ + " calibrate-scalar --quiet" + args + " --db " + db_ + " --format json > " +
                                       (dir_ / "scalar.json").string()).status;
    if (setup_ == 0)
      setup_ = fgmcal::test::run_command(bin_ + " estimate-euler" + args + " --indices " + (dir_ / "indices").string() +
                                         " --scalar " + (dir_ / "scalar.json").string() + " --select night --external dst --db " + db_ +
                                         " --format csv").status;
    run_ = fgmcal::test::run_command(bin_ + " report --db " + db_ + " --out " + (dir_ / "report").string());
  }
  static fs::path dir_;
  static std::string bin_, db_;
  static int setup_;
  static fgmcal::test::RunResult run_;
};
fs::path Report::dir_;
std::string Report::bin_, Report::db_;
int Report::setup_ = -1;
fgmcal::test::RunResult Report::run_;

TEST_F(Report, EveryFigureIsAValidImageOfItsSize) {
  ASSERT_EQ(setup_, 0);
  ASSERT_EQ(run_.status, 0) << run_.out;
  EXPECT_EQ(run_.out.find("gnuplot:"), std::string::npos) << "gnuplot warned: " << run_.out;
  const fs::path r = dir_ / "report";
  // The figures a history of scalar days and Euler segments (with residuals) must give, with their sizes.
  const std::vector<std::tuple<std::string, std::uint32_t, std::uint32_t>> figures{
      {"fig1_parameters", 1000, 1300}, {"fig2_euler", 1000, 1200}, {"fig2b_periodogram", 1000, 900},
      {"fig3_residuals_model", 1000, 760}, {"fig4_residuals_vfm", 1000, 760}};
  for (const auto& [stem, w, h] : figures) {
    const std::string png = read_file(r / (stem + ".png"));
    ASSERT_GT(png.size(), 20000u) << stem << ".png: too small to hold a drawn figure";
    EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << stem;
    EXPECT_EQ(png.substr(12, 4), "IHDR") << stem;
    EXPECT_EQ(be32(png, 16), w) << stem;
    EXPECT_EQ(be32(png, 20), h) << stem;
    const std::string svg = read_file(r / (stem + ".svg"));
    EXPECT_GT(svg.size(), 20000u) << stem << ".svg";
    EXPECT_NE(svg.find("<svg"), std::string::npos) << stem;
    EXPECT_NE(svg.find("</svg>"), std::string::npos) << stem << ".svg is cut short";
    const std::string html = read_file(r / "report.html");
    EXPECT_NE(html.find("src=\"" + stem + ".svg\""), std::string::npos) << stem << " not in report.html";
  }
  const std::string pdf = read_file(r / "report.pdf");
  ASSERT_EQ(pdf.substr(0, 5), "%PDF-");
  std::size_t pages = 0;
  for (std::size_t at = 0; (at = pdf.find("/Type /Page\n", at)) != std::string::npos; ++at) ++pages;
  if (pages == 0)
    for (std::size_t at = 0; (at = pdf.find("/Type /Page ", at)) != std::string::npos; ++at) ++pages;
  EXPECT_EQ(pages, figures.size()) << "one PDF page a figure";
}

TEST_F(Report, TablesHoldTheNumbersOfTrendAndPeriodogram) {
  ASSERT_EQ(run_.status, 0) << run_.out;
  const json t = fgmcal::test::read_json(dir_ / "report" / "report.json");
  ASSERT_EQ(t["table1"].size(), 9u);
  // The period: none was asked, so the span of the stored days (8 from 2023-11-20), the last inclusive.
  const json scalar = json::parse(fgmcal::test::run_command(bin_ + " history --format json --db " + db_ + " scalar", false).out);
  EXPECT_EQ(t["period"]["from"], scalar.front()["date"]);
  EXPECT_EQ(t["period"]["to"], scalar.back()["date"]);
  EXPECT_EQ(t["period"]["to_inclusive"], true);
  const std::string html = read_file(dir_ / "report" / "report.html");
  // What is not shown is listed (no inversion stored here), and the two temperatures' own
  // correlation, which says whether Table 1's two columns can differ.
  bool inversions_listed = false;
  for (const auto& n : t["notes"]) inversions_listed = inversions_listed || n.get<std::string>().find("no joint inversion") != std::string::npos;
  EXPECT_TRUE(inversions_listed) << t["notes"];
  EXPECT_TRUE(t["temperature_correlation"].is_number());
  // Each periodogram panel says how significant its strongest period is, with the table's number.
  const std::string fig2b = read_file(dir_ / "report" / "fig2b_periodogram.svg");
  int panels = 0;
  for (const auto& row : t["table2"]) {
    if (row["periodogram"].is_null()) continue;
    ++panels;
    const double fa = row["periodogram"]["false_alarm"].get<double>();
    char want[64];
    std::snprintf(want, sizeof want, "false-alarm probability %.2g", fa);
    EXPECT_NE(fig2b.find(want), std::string::npos) << want;
    EXPECT_NE(fig2b.find(fa < 0.01 ? "(significant)" : "(not significant"), std::string::npos);
  }
  EXPECT_EQ(panels, 3);  // eight daily segments: a periodogram per angle
  for (const auto& row : t["table1"]) {
    const std::string p = row["param"];
    const auto r = fgmcal::test::run_command(bin_ + " trend --json --db " + db_ + " --param " + p, false);
    ASSERT_EQ(r.status, 0) << r.out;
    const json tr = json::parse(r.out);
    // The same series and the same code: equal to the last bit.
    for (const char* k : {"mean", "slope_per_day", "slope_sigma_per_day", "std_about_trend", "correlation_t_sensor",
                          "correlation_t_electronics"})
      EXPECT_EQ(row[k].get<double>(), tr[k].get<double>()) << p << " " << k;
    EXPECT_EQ(row["n"], tr["n"]) << p;
    EXPECT_EQ(row["n"].get<int>(), 8) << p;  // every simulated day is usable
    EXPECT_NE(html.find("<th scope=\"row\">" + p + "</th>"), std::string::npos) << p;
  }
  ASSERT_EQ(t["table2"].size(), 3u);
  for (const auto& row : t["table2"]) {
    const std::string p = row["param"];
    const json tr = json::parse(fgmcal::test::run_command(bin_ + " trend --json --db " + db_ + " --param " + p, false).out);
    EXPECT_EQ(row["mean"].get<double>(), tr["mean"].get<double>()) << p;
    EXPECT_EQ(row["std_about_trend"].get<double>(), tr["std_about_trend"].get<double>()) << p;
    const json pg = json::parse(fgmcal::test::run_command(bin_ + " periodogram --json --db " + db_ + " --param " + p, false).out);
    EXPECT_EQ(row["periodogram"]["period_days"].get<double>(), pg["period_days"].get<double>()) << p;
    EXPECT_EQ(row["periodogram"]["false_alarm"].get<double>(), pg["false_alarm"].get<double>()) << p;
  }
  // Residual statistics pooled over the segments: as many values as the segments' own counts.
  const json seg = json::parse(fgmcal::test::run_command(bin_ + " history --format json --db " + db_ + " euler", false).out);
  double n = 0;
  for (const auto& s : seg)
    if (s.value("usable", false)) n += s["residuals"]["model"]["F"]["n"].get<double>();
  EXPECT_GT(n, 0.0);
  EXPECT_EQ(t["residuals"]["model"]["F"]["n"].get<double>(), n);
  // Night side with the Dst terms: the scalar residual is the simulated noise and the unmodelled
  // night-side fields, a few tenths of a nT (5 nT without the selection).
  EXPECT_LT(t["residuals"]["model"]["F"]["std"].get<double>(), 1.0);
}

TEST_F(Report, AnEmptyHistorySaysWhatIsMissingAndAMissingGnuplotIsNamed) {
  const fs::path empty = dir_ / "empty.db";
  {
    // A database with the schema and nothing in it: opened read-write once by a store user.
    const auto r = fgmcal::test::run_command(bin_ + " calibrate-scalar --telemetry " + (dir_ / "indices").string() +
                                             " --preflight " + (dir_ / "preflight.json").string() + " --db " + empty.string());
    ASSERT_TRUE(fs::exists(empty)) << r.out;
  }
  // Nothing stored, or nothing in the period asked for: exit 2, saying so, and no file claimed or written.
  for (const auto& [db, from] : {std::pair{empty.string(), std::string()}, std::pair{db_, std::string(" --from 2030-01-01")}}) {
    const fs::path out = dir_ / ("empty-report" + std::to_string(from.size()));
    const auto r = fgmcal::test::run_command(bin_ + " report --db " + db + from + " --out " + out.string());
    EXPECT_EQ(r.status, 2) << r.out;
    EXPECT_NE(r.out.find("nothing to report"), std::string::npos) << r.out;
    EXPECT_EQ(r.out.find("report.pdf"), std::string::npos) << r.out;
    EXPECT_FALSE(fs::exists(out)) << r.out;
  }
  const auto g = fgmcal::test::run_command(bin_ + " report --gnuplot /nonexistent/gnuplot --db " + db_ + " --out " +
                                           (dir_ / "no-gnuplot").string());
  EXPECT_EQ(g.status, 1);
  EXPECT_NE(g.out.find("/nonexistent/gnuplot: cannot start"), std::string::npos) << g.out;
}

}  // namespace
