// Index readers on the providers' real sample files, and the writers.
#include <gtest/gtest.h>

#include <sys/resource.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "../support/csv.hpp"
#include "fgmcal/auxdata/indices.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/sim/environment.hpp"

using namespace fgmcal;
using auxdata::GeomagneticIndices;
using fgmcal::test::shared_data;

namespace {
std::filesystem::path temp_dir(const std::string& name) {
  auto d = std::filesystem::temp_directory_path() / ("fgmcal-test-" + name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}
}  // namespace

TEST(Indices, GfzDailyRowsOfJanuary2024) {
  GeomagneticIndices idx;
  const auto r = idx.add_file(shared_data("indices/Kp_ap_Ap_SN_F107_2024-01.txt"));
  EXPECT_EQ(r.format, auxdata::IndexFormat::gfz_kp_daily);
  EXPECT_TRUE(r.problems.empty()) << r.problems.front();
  EXPECT_EQ(r.values, 31u * 8u);
  const double d = time::mjd2000_from_date(2024, 1, 1);
  EXPECT_DOUBLE_EQ(idx.kp(d + 0.01), 0.667);   // Kp1 of 2024-01-01
  EXPECT_DOUBLE_EQ(idx.kp(d + 0.99), 4.000);   // Kp8
  EXPECT_DOUBLE_EQ(idx.kp(d + 30 + 0.3), 1.333);  // 2024-01-31, third interval (06-09 UT)
  EXPECT_TRUE(std::isnan(idx.kp(d + 40)));
}

TEST(Indices, WdcDstWithTouchingFillValues) {
  GeomagneticIndices idx;
  const auto r = idx.add_file(shared_data("indices/SW_OPER_AUX_DST_2F_20160720T000000_20160722T055959_0001.DBL"));
  EXPECT_EQ(r.format, auxdata::IndexFormat::wdc_dst);
  EXPECT_TRUE(r.problems.empty());
  const double d20 = time::mjd2000_from_date(2016, 7, 20);
  EXPECT_DOUBLE_EQ(idx.dst_hourly(d20 + 0.5 / 24), 43.0);
  EXPECT_DOUBLE_EQ(idx.dst_hourly(d20 + 23.5 / 24), -14.0);
  EXPECT_DOUBLE_EQ(idx.dst_hourly(d20 + 1 + 0.5 / 24), -13.0);
  EXPECT_DOUBLE_EQ(idx.dst_hourly(d20 + 2 + 5.5 / 24), -8.0);   // "-8" touching the first 9999
  EXPECT_TRUE(std::isnan(idx.dst_hourly(d20 + 2 + 6.5 / 24)));  // fill
  EXPECT_TRUE(std::isnan(idx.dst_hourly(d20 + 3.5)));           // an all-fill day
  // dDst/dt from consecutive hours: 27 − 43 = −16 nT/h at 01 UT.
  EXPECT_DOUBLE_EQ(idx.ddst_dt(d20 + 1.5 / 24), -16.0);
  // Between hour centres Dst is interpolated: halfway between 00:30 (43) and 01:30 (27).
  EXPECT_DOUBLE_EQ(idx.dst(d20 + 1.0 / 24), 35.0);
}

TEST(Indices, Omni2HourlyBy) {
  GeomagneticIndices idx;
  const auto r20 = idx.add_file(shared_data("indices/omni2_2020_sample.dat"));
  const auto r00 = idx.add_file(shared_data("indices/omni2_2000_sample.dat"));
  EXPECT_EQ(r20.format, auxdata::IndexFormat::omni2);
  EXPECT_EQ(r00.format, auxdata::IndexFormat::omni2);
  EXPECT_EQ(r20.values, 11u);  // 11 rows (the last without a final newline)
  EXPECT_EQ(r00.values, 25u);
  EXPECT_DOUBLE_EQ(idx.imf_by(time::mjd2000_from_date(2020, 1, 1) + 0.5 / 24), -0.6);
  EXPECT_DOUBLE_EQ(idx.imf_by(time::mjd2000_from_date(2000, 1, 1) + 0.5 / 24), 2.2);
}

TEST(Indices, FormatByContentNotName) {
  const auto dir = temp_dir("indices-names");
  std::filesystem::copy_file(shared_data("indices/omni2_2020_sample.dat"), dir / "dst2401.txt");
  std::ofstream(dir / "notes.txt") << "this is not an index file\n";
  GeomagneticIndices idx;
  const auto reports = idx.add_folder(dir.string());
  ASSERT_EQ(reports.size(), 2u);
  EXPECT_EQ(reports[0].format, auxdata::IndexFormat::omni2);  // named like a Dst file, read as OMNI2
  EXPECT_EQ(reports[1].format, auxdata::IndexFormat::unknown);
  ASSERT_EQ(reports[1].problems.size(), 1u);
  EXPECT_NE(reports[1].problems[0].find("notes.txt"), std::string::npos);
}

TEST(Indices, MalformedLinesAreReportedAndSkipped) {
  const auto dir = temp_dir("indices-bad");
  std::ifstream in(shared_data("indices/SW_OPER_AUX_DST_2F_20160720T000000_20160722T055959_0001.DBL"));
  std::string l1, l2;
  std::getline(in, l1);
  std::getline(in, l2);
  std::string bad = l2;
  bad[30] = 'x';
  std::ofstream(dir / "dst.txt") << l1 << "\n" << bad << "\n";
  GeomagneticIndices idx;
  const auto r = idx.add_file((dir / "dst.txt").string());
  ASSERT_EQ(r.problems.size(), 1u);
  EXPECT_NE(r.problems[0].find("dst.txt:2:"), std::string::npos) << r.problems[0];
  EXPECT_DOUBLE_EQ(idx.dst_hourly(time::mjd2000_from_date(2016, 7, 20) + 0.5 / 24), 43.0);  // good line kept
}

TEST(Indices, LaterVersionWins) {
  const auto dir = temp_dir("indices-version");
  GeomagneticIndices a;
  const double day = time::mjd2000_from_date(2024, 2, 1);
  for (int h = 0; h < 24 * 29; ++h) a.set_dst(day + h / 24.0, -10.0);
  a.write_dst_wdc((dir / "final.txt").string(), 2024, 2, 1, false);
  GeomagneticIndices b;
  for (int h = 0; h < 24 * 29; ++h) b.set_dst(day + h / 24.0, -20.0);
  b.write_dst_wdc((dir / "realtime.txt").string(), 2024, 2, 1, true);
  GeomagneticIndices idx;
  idx.add_file((dir / "final.txt").string());
  idx.add_file((dir / "realtime.txt").string());  // read later, but real-time of the same version digit
  EXPECT_DOUBLE_EQ(idx.dst_hourly(day + 0.1), -10.0);
}

TEST(Indices, WritersRoundTripThroughTheReaders) {
  const auto dir = temp_dir("indices-roundtrip");
  sim::IndexParams p;
  const double first = time::mjd2000_from_date(2023, 12, 30);
  const GeomagneticIndices src = sim::synthesize_indices(p, first, 5, 42);
  src.write_kp_gfz_3hourly((dir / "Kp_ap_since_1932.txt").string(), first, 5);
  src.write_dst_wdc((dir / "dst2312.txt").string(), 2023, 12);
  src.write_dst_wdc((dir / "dst2401.txt").string(), 2024, 1);
  src.write_omni2((dir / "omni2_2023.dat").string(), first, 48);
  src.write_omni2((dir / "omni2_2024.dat").string(), first + 2, 72);
  GeomagneticIndices back;
  for (const auto& r : back.add_folder(dir.string())) EXPECT_TRUE(r.problems.empty()) << r.path;
  int n = 0;
  for (double t = first + 0.01; t < first + 5; t += 1.0 / 24) {
    EXPECT_DOUBLE_EQ(back.dst_hourly(t), src.dst_hourly(t));
    EXPECT_DOUBLE_EQ(back.kp(t), src.kp(t));
    EXPECT_DOUBLE_EQ(back.imf_by(t), src.imf_by(t));
    ++n;
  }
  EXPECT_EQ(n, 120);
}

// Memory bounded by the input: a real Dst file followed by a million one-character bad lines
// took ~150 bytes a line of problems (path and message each). Now the first 100 are listed, the
// rest counted, and reading the 2 MB file grows the peak memory by less than 24 times its size
// (the lines held as strings while the format is recognised: 32 octets each, 16 times here).
TEST(Indices, AFileOfBadLinesCostsASmallMultipleOfItsSize) {
  std::ifstream in(shared_data("indices/SW_OPER_AUX_DST_2F_20160720T000000_20160722T055959_0001.DBL"));
  const std::string good((std::istreambuf_iterator<char>(in)), {});
  const auto dir = temp_dir("indices-bad-lines");
  const auto path = dir / "dst-then-junk.dat";
  {
    std::ofstream out(path);
    out << good;
    for (int i = 0; i < 1000000; ++i) out << "x\n";
  }
  const auto size = std::filesystem::file_size(path);
  rusage before{};
  ::getrusage(RUSAGE_SELF, &before);
  GeomagneticIndices idx;
  const auto r = idx.add_file(path.string());
  rusage after{};
  ::getrusage(RUSAGE_SELF, &after);
  EXPECT_EQ(r.format, auxdata::IndexFormat::wdc_dst);
  EXPECT_EQ(r.problems.size(), auxdata::IndexLoadReport::kMaxListed + 1);
  EXPECT_EQ(r.problem_count(), 1000000u);
  EXPECT_GT(r.values, 0u);
  const long grown_kb = after.ru_maxrss - before.ru_maxrss;
#if defined(__SANITIZE_ADDRESS__)
  // AddressSanitizer's red zones and quarantine multiply every small allocation: the bound is
  // the Release build's (the problems list above is bounded in both).
  (void)grown_kb;
  (void)size;
#else
  EXPECT_LT(grown_kb * 1024, static_cast<long>(24 * size)) << grown_kb << " kB grown for a " << size << "-octet file";
#endif
  std::filesystem::remove_all(dir);
}
