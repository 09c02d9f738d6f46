// Field models against values computed by other implementations
// (../shared/data/reference, conventions in ../shared/data/README.md).
#include <gtest/gtest.h>

#include <cmath>

#include "../support/csv.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/geomag/io.hpp"

using namespace fgmcal;
using fgmcal::test::shared_data;

namespace {
constexpr double kDeg = frames::kDegToRad;

geomag::FieldModel model(std::initializer_list<const char*> files, const geomag::ShcReadOptions& o = {}) {
  geomag::FieldModel m;
  for (const char* f : files) m.add(geomag::read_model(shared_data(std::string("models/") + f), o));
  return m;
}

// `tolerance_2020`: see the IGRF-13 test below.
// The field of a model in geodetic north/east/down at a WGS84 position (as the WMM tables give it).
frames::Vec3 geodetic_ned(const geomag::FieldModel& m, double decimal_year, double height_km, double lat_deg, double lon_deg) {
  const frames::Geodetic g{lat_deg * kDeg, lon_deg * kDeg, height_km * 1000.0};
  const frames::Spherical s = frames::spherical_from_cartesian(frames::cartesian_from_geodetic(g));
  const geomag::FieldRtp b = m.at({time::mjd2000_from_decimal_year_calendar(decimal_year), s.r / 1000.0, s.theta, s.phi});
  return frames::geodetic_ned_from_geocentric_nec({-b.theta, b.phi, -b.r}, frames::geodetic_minus_geocentric_latitude(g));
}

void check_pyigrf(const char* table, const char* file, double tolerance_2020 = 0.011) {
  const auto t = test::read_csv(shared_data(std::string("reference/") + table));
  const auto m = model({file});
  ASSERT_FALSE(t.rows.empty());
  for (const auto& row : t.rows) {
    const double year = std::stod(row[0]);
    const geomag::FieldPoint p{time::mjd2000_from_decimal_year_calendar(year), std::stod(row[3]),
                               std::stod(row[1]) * kDeg, std::stod(row[2]) * kDeg};
    const geomag::FieldRtp b = m.at(p);
    // The table is rounded to 0.01 nT: ≤ 0.005 nT rounding + float noise → 0.011 nT.
    const double tol = year == 2020.0 ? tolerance_2020 : 0.011;
    EXPECT_NEAR(-b.theta, std::stod(row[4]), tol) << table << " year " << year;
    EXPECT_NEAR(b.phi, std::stod(row[5]), tol) << table << " year " << year;
    EXPECT_NEAR(-b.r, std::stod(row[6]), tol) << table << " year " << year;
  }
}
}  // namespace

TEST(Reference, PyIgrf14) { check_pyigrf("pyigrf_igrf14_test_values.csv", "IGRF14.shc"); }
// pyIGRF's IGRF-13 test values come from the SHC file pyIGRF ships
// (SHC_files/IGRF13.SHC), whose IGRF-2020 column differs from the released
// IGRF13.shc in several coefficients by 0.1 nT (e.g. h_3^2 241.9 vs 241.8,
// h_5^5 98.9 vs 98.8); pyIGRF's own test allows 1 %. For the 2020 row the
// bound is therefore the effect of such differences at r = 6700 km
// (≈ 0.1 nT per coefficient, a handful of them): 0.5 nT. Every other row
// is the same DGRF and is held to the table's rounding.
TEST(Reference, PyIgrf13) { check_pyigrf("pyigrf_igrf13_test_values.csv", "IGRF13.shc", 0.5); }

TEST(Reference, Wmm2025OfficialTable) {
  const auto rows = test::read_numbers(shared_data("reference/WMM2025_TEST_VALUES.txt"));
  const auto m = model({"WMM2025.COF"});
  ASSERT_EQ(rows.size(), 12u);
  for (const auto& r : rows) {
    const frames::Vec3 ned = geodetic_ned(m, r[0], r[1], r[2], r[3]);
    const double h = std::hypot(ned.x(), ned.y()), f = ned.norm();
    // The official table is rounded to 0.1 nT and 0.01°.
    EXPECT_NEAR(ned.x(), r[4], 0.1) << "WMM row at " << r[0] << " " << r[2];
    EXPECT_NEAR(ned.y(), r[5], 0.1);
    EXPECT_NEAR(ned.z(), r[6], 0.1);
    EXPECT_NEAR(h, r[7], 0.1);
    EXPECT_NEAR(f, r[8], 0.1);
    EXPECT_NEAR(std::atan2(ned.z(), h) / kDeg, r[9], 0.01);
    EXPECT_NEAR(std::atan2(ned.y(), ned.x()) / kDeg, r[10], 0.01);
  }
}

TEST(Reference, EoxmagmodValues) {
  const auto t = test::read_csv(shared_data("reference/eoxmagmod_model_reference_values.csv"));
  const int c_cls = t.col("test_class"), c_t = t.col("time_mjd2000"), c_lat = t.col("lat_deg"),
            c_lon = t.col("lon_deg"), c_r = t.col("radius_km"), c_n = t.col("B_north_nT"),
            c_e = t.col("B_east_nT"), c_u = t.col("B_radial_up_nT");
  int checked = 0;
  // eoxmagmod maps decimal years to MJD2000 with calendar years for every
  // model (its CHAOS loader too), unlike ChaosMagPy's 365.25-day years; the
  // convention is a named option of the reader, so read as eoxmagmod does.
  geomag::ShcReadOptions eox;
  eox.years = geomag::YearConvention::calendar;
  for (const auto& row : t.rows) {
    const std::string cls = row[c_cls];
    geomag::FieldModel m;
    geomag::EvalOptions o;
    double sign_vertical = 1.0;  // column holds B_radial_up, except the composed case (Z down)
    if (cls == "TestIGRF13") {
      m = model({"IGRF13.shc"}, eox);
    } else if (cls == "TestIGRF14") {
      m = model({"IGRF14.shc"}, eox);
    } else if (cls == "TestCHAOSStatic") {
      m = model({"CHAOS-8.1_static.shc"}, eox);
    } else if (cls == "TestCHAOSCore") {
      m = model({"CHAOS-8.1_core.shc"}, eox);
    } else if (cls == "TestCHAOSCombined") {
      m = model({"CHAOS-8.1_core.shc", "CHAOS-8.1_static.shc"}, eox);
    } else if (cls == "TestComposedModelDiffConstrained") {
      m = model({"CHAOS-8.1_core.shc"}, eox);
      o.nmax = 4;  // core degrees 1-4, as the table's own note says
      sign_vertical = -1.0;
    } else {
      continue;  // models not shipped in shared/data (IGRF11/12, WMM2015, SIFM, LCS-1, MF7)
    }
    const geomag::FieldPoint p{std::stod(row[c_t]), std::stod(row[c_r]), (90.0 - std::stod(row[c_lat])) * kDeg,
                               std::stod(row[c_lon]) * kDeg};
    const geomag::FieldRtp b = m.at(p, o);
    // eoxmagmod and ChaosMagPy agree on CHAOS-8.1 to ~0.013 nT (different
    // time handling); 0.02 nT covers that and the IGRF cases exactly.
    EXPECT_NEAR(-b.theta, std::stod(row[c_n]), 0.02) << cls;
    EXPECT_NEAR(b.phi, std::stod(row[c_e]), 0.02) << cls;
    EXPECT_NEAR(sign_vertical * b.r, std::stod(row[c_u]), 0.02) << cls;
    ++checked;
  }
  EXPECT_EQ(checked, 6);
}

TEST(Reference, ChaosMagPyChaos718MssPeriod) {
  const auto t = test::read_csv(shared_data("reference/chaosmagpy_chaos7.18_mss1_period.csv"));
  const auto core = model({"CHAOS-7.18_core.shc"});
  const auto stat_model = geomag::read_shc(shared_data("models/CHAOS-7_static.shc"));
  ASSERT_EQ(t.rows.size(), 200u);
  std::vector<geomag::FieldPoint> pts;
  for (const auto& row : t.rows) {
    pts.push_back({std::stod(row[0]), std::stod(row[3]), std::stod(row[1]) * kDeg, std::stod(row[2]) * kDeg});
  }
  // Core: the batch path (the one the pipeline uses) and the single-point path.
  std::vector<geomag::FieldRtp> bc(pts.size());
  core.evaluate(pts, bc);

  // Static columns: the degree 21-110 field of CHAOS-7_static.shc, computed
  // by ChaosMagPy from the file's own coefficient vector (which starts at
  // degree 21) with nmin=21, nmax=110.
  geomag::EvalOptions so;
  so.nmin = 21;
  so.nmax = 110;
  const geomag::FieldModel stat({stat_model});
  std::vector<geomag::FieldRtp> bs(pts.size());
  stat.evaluate(pts, bs, so);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const auto& row = t.rows[i];
    // Tabulated to 1e-6 nT; the tolerance for both parts is 0.02 nT.
    EXPECT_NEAR(bc[i].r, std::stod(row[4]), 0.02) << "row " << i;
    EXPECT_NEAR(bc[i].theta, std::stod(row[5]), 0.02) << "row " << i;
    EXPECT_NEAR(bc[i].phi, std::stod(row[6]), 0.02) << "row " << i;
    EXPECT_NEAR(bs[i].r, std::stod(row[7]), 0.02) << "row " << i;
    EXPECT_NEAR(bs[i].theta, std::stod(row[8]), 0.02) << "row " << i;
    EXPECT_NEAR(bs[i].phi, std::stod(row[9]), 0.02) << "row " << i;
    const geomag::FieldRtp one = core.at(pts[i]);
    EXPECT_NEAR(one.r, bc[i].r, 1e-6);
    const geomag::FieldRtp one_static = stat.at(pts[i], so);  // single-point path agrees with the batch
    EXPECT_NEAR(one_static.r, bs[i].r, 1e-6);
  }
}

TEST(Reference, Wmm2020OfficialHundredPoints) {
  const auto rows = test::read_numbers(shared_data("reference/WMM2020_TEST_VALUES.txt"));
  const auto m = model({"WMM2020.COF"});
  ASSERT_EQ(rows.size(), 100u);
  for (const auto& r : rows) {
    // Fields: date, height km, lat, lon, D, I, H, X, Y, Z, F (geodetic, WGS84).
    const frames::Vec3 ned = geodetic_ned(m, r[0], r[1], r[2], r[3]);
    const double h = std::hypot(ned.x(), ned.y());
    // Rounded to 0.1 nT and 0.01°.
    EXPECT_NEAR(std::atan2(ned.y(), ned.x()) / kDeg, r[4], 0.01) << "row at " << r[0] << " " << r[2] << " " << r[3];
    EXPECT_NEAR(std::atan2(ned.z(), h) / kDeg, r[5], 0.01);
    EXPECT_NEAR(h, r[6], 0.1);
    EXPECT_NEAR(ned.x(), r[7], 0.1);
    EXPECT_NEAR(ned.y(), r[8], 0.1);
    EXPECT_NEAR(ned.z(), r[9], 0.1);
    EXPECT_NEAR(ned.norm(), r[10], 0.1);
  }
}
