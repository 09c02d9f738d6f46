// Model files: readers' errors, validity windows, SHC variants, writing back.
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "../support/csv.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/geomag/io.hpp"

using namespace fgmcal;
using fgmcal::test::shared_data;

namespace {
std::string temp_file(const std::string& name, const std::string& content) {
  const auto dir = std::filesystem::temp_directory_path() / "fgmcal-test-models";
  std::filesystem::create_directories(dir);
  const auto p = dir / name;
  std::ofstream(p) << content;
  return p.string();
}

std::string error_of(const std::string& path) {
  try {
    geomag::read_model(path);
  } catch (const geomag::ModelFileError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(ModelFiles, MalformedShcNamesFileAndLine) {
  const std::string base = "# test\n1 1 2 2 1\n2000.0 2005.0\n1 0 -29000 -29010\n1 1 -1500 -1510\n";
  const auto bad_value = temp_file("bad_value.shc", base + "1 -1 4800 4x00\n");
  EXPECT_NE(error_of(bad_value).find("bad_value.shc:6:"), std::string::npos) << error_of(bad_value);
  const auto missing = temp_file("missing.shc", base);
  EXPECT_NE(error_of(missing).find("expected 3"), std::string::npos) << error_of(missing);
  const auto header = temp_file("header.shc", "# x\n1 1 2\n2000 2005\n");
  EXPECT_NE(error_of(header).find("header.shc:2:"), std::string::npos);
  const auto degree = temp_file("degree.shc", base + "1 -1 1 2\n2 0 1 1\n");
  EXPECT_NE(error_of(degree).find("degree.shc:7:"), std::string::npos);
  EXPECT_NE(error_of("/nonexistent/x.shc").find("/nonexistent/x.shc"), std::string::npos);
  const auto cof = temp_file("bad.COF", "    2025.0            WMM-2025        11/13/2024\n  1  0  -29351.8  0.0  12.0\n");
  EXPECT_NE(error_of(cof).find("bad.COF:2:"), std::string::npos) << error_of(cof);
}

// Small headers that asked for huge allocations (790 MB, 16 GB) are refused before anything is allocated.
TEST(ModelFiles, HeaderAskingForMoreThanTheFileHoldsIsRefused) {
  std::string pad(700, '#');
  const auto wide = temp_file("wide.shc", "# " + pad + "\n1 1000 100 1 1\n2000\n");
  EXPECT_NE(error_of(wide).find("wide.shc:2: the header asks for degrees 1-1000 at 100 epochs"), std::string::npos)
      << error_of(wide);
  const auto order = temp_file("order.shc", "1 1 2 2000000000 1\n2000 2005\n");
  EXPECT_NE(error_of(order).find("order.shc:1: spline order must be in 1..20"), std::string::npos) << error_of(order);
  const auto epochs = temp_file("epochs.shc", "1 1 2000000000 2 1\n2000 2005\n");
  EXPECT_NE(error_of(epochs).find("more than the file's"), std::string::npos) << error_of(epochs);
}

// The amplification an attack found: a 1 MB file (comments as padding) whose header asks for
// degree 1000 alone at 240 epochs passes the rows check (2001 rows fit) while the model would
// hold degrees 1-1000 at every epoch (3.9 GB). Refused before allocating: the reader's peak
// memory grows by far less than the model would take (200 MB: the file's lines and slack).
TEST(ModelFiles, AHeaderOfHighDegreesFewRowsIsRefusedBeforeAllocating) {
  std::string epochs;
  for (int k = 0; k < 240; ++k) epochs += std::to_string(2000 + k) + " ";
  const auto amplified = temp_file("amplified.shc", "# " + std::string(1000000, 'x') + "\n1000 1000 240 1 1\n" + epochs + "\n");
  rusage before{};
  ::getrusage(RUSAGE_SELF, &before);
  const std::string why = error_of(amplified);
  rusage after{};
  ::getrusage(RUSAGE_SELF, &after);
  EXPECT_NE(why.find("amplified.shc:2: the header's degrees 1-1000 at 240 epochs (order 1) would take"), std::string::npos)
      << why;
  EXPECT_LT(after.ru_maxrss - before.ru_maxrss, 200 * 1024) << "kB of peak memory grown while refusing it";
  // A real model is well inside the bound (CHAOS-7's core field: degrees 1-20, many epochs, order 6).
  EXPECT_EQ(error_of(std::string(FGMCAL_SOURCE_DIR) + "/config/models/CHAOS-7.18_core.shc"), "");
}

TEST(ModelFiles, ValidityWindow) {
  const auto m = geomag::FieldModel::load({shared_data("models/IGRF14.shc")});
  const geomag::FieldPoint p{time::mjd2000_from_decimal_year_calendar(2031.0), 6800.0, 1.0, 1.0};
  EXPECT_THROW((void)m.at(p), geomag::OutsideValidity);
  geomag::EvalOptions o;
  o.extrapolate = true;
  EXPECT_NO_THROW((void)m.at(p, o));
  // The last epoch itself is inside.
  EXPECT_NO_THROW((void)m.at({time::mjd2000_from_decimal_year_calendar(2030.0), 6800.0, 1.0, 1.0}));
}

TEST(ModelFiles, SevenFieldHeaderOfSwarmMco) {
  const auto m = geomag::read_shc(shared_data("models/SW_OPER_MCO_SHA_2D.shc"));
  EXPECT_EQ(m.nmin, 1);
  EXPECT_EQ(m.nmax, 20);
  ASSERT_TRUE(m.valid_from && m.valid_to);
  EXPECT_DOUBLE_EQ(*m.valid_from, 2013.9);
  EXPECT_DOUBLE_EQ(*m.valid_to, 2018.0);
  EXPECT_THROW((void)m.coefficients(m.mjd2000(2018.5)), geomag::OutsideValidity);
  EXPECT_NEAR(m.coefficients(m.mjd2000(2016.0))[0], -29440.0, 30.0);  // g10 about −29.44 µT in 2016
}

TEST(ModelFiles, ChaosSplineReproducesItsTabulatedSamples) {
  // The B-spline is fitted to the tabulated values, which are samples of it.
  const std::string path = shared_data("models/CHAOS-7.18_core.shc");
  const auto m = geomag::read_shc(path);
  EXPECT_EQ(m.years, geomag::YearConvention::days_365_25);
  std::ifstream in(path);
  std::string line;
  std::vector<double> epochs, g10, h11;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream s(line);
    std::vector<double> v;
    double x;
    while (s >> x) v.push_back(x);
    if (v.size() == 5) continue;  // header
    if (epochs.empty()) {
      epochs = v;
      continue;
    }
    if (v[0] == 1 && v[1] == 0) g10.assign(v.begin() + 2, v.end());
    if (v[0] == 1 && v[1] == -1) h11.assign(v.begin() + 2, v.end());
  }
  ASSERT_EQ(epochs.size(), 276u);
  for (std::size_t i = 0; i < epochs.size(); i += 7) {
    const auto c = m.coefficients(m.mjd2000(epochs[i]));
    // The file gives 8 decimals; the least-squares reconstruction is exact to rounding.
    EXPECT_NEAR(c[0], g10[i], 1e-6) << "epoch " << epochs[i];
    EXPECT_NEAR(c[2], h11[i], 1e-6) << "epoch " << epochs[i];
  }
}

TEST(ModelFiles, CofReader) {
  const auto m = geomag::read_model(shared_data("models/WMM2025.COF"));
  EXPECT_EQ(m.nmax, 12);
  EXPECT_DOUBLE_EQ(*m.valid_from, 2025.0);
  EXPECT_DOUBLE_EQ(*m.valid_to, 2030.0);
  const auto c = m.coefficients(m.mjd2000(2026.0));
  EXPECT_NEAR(c[0], -29351.8 + 12.0, 1e-9);                   // g10 + 1 yr of SV
  EXPECT_NEAR(c[geomag::coefficient_index(1, -1)], 4545.4 - 21.5, 1e-9);  // h11
}

TEST(ModelFiles, ShcWrittenReadsBackIdentically) {
  std::mt19937 rng(1);
  std::normal_distribution<double> d(0.0, 1000.0);
  const int nmax = 19;
  std::vector<double> c(geomag::coefficient_count(nmax));
  for (auto& v : c) v = d(rng);
  const auto path = temp_file("written.shc", "");
  geomag::write_shc(path, c, 1, nmax, 2024.0, "test model\nsecond line");
  const auto m = geomag::read_shc(path);
  EXPECT_TRUE(m.is_static());
  EXPECT_EQ(m.nmax, nmax);
  EXPECT_EQ(m.coefficients(0.0), c);  // bit for bit
}

TEST(ModelFiles, AlongTrackBatchMatchesSinglePointsAcrossSplineBreaks) {
  const auto m = geomag::FieldModel::load(
      {shared_data("models/CHAOS-7.18_core.shc"), shared_data("models/CHAOS-7_static.shc")});
  const auto& core = m.parts()[0];
  // Two hours either side of a spline break, 1 sample per 10 s, moving ~76 km per sample.
  const double brk = core.mjd2000(core.tdep.breaks()[40]);
  std::vector<geomag::FieldPoint> pts;
  for (int i = -720; i <= 720; ++i) {
    const double u = i * 0.0115;
    pts.push_back({brk + i * 10.0 / 86400.0, 6821.0, 1.5708 - 0.7 * std::sin(u), std::fmod(0.3 + u, 6.28)});
  }
  std::vector<geomag::FieldRtp> batch(pts.size());
  geomag::EvalOptions o;
  o.nmax = 60;
  m.evaluate(pts, batch, o);
  double worst = 0.0;
  for (std::size_t i = 0; i < pts.size(); i += 13) {
    const auto one = m.at(pts[i], o);
    worst = std::max({worst, std::abs(one.r - batch[i].r), std::abs(one.theta - batch[i].theta),
                      std::abs(one.phi - batch[i].phi)});
  }
  // The batch carries coefficients by their local rate over ≤ 30 min: the
  // neglected ½·c̈·Δt² is ~1e-8 nT for CHAOS; 1e-6 nT leaves room for rounding.
  EXPECT_LT(worst, 1e-6);
}
