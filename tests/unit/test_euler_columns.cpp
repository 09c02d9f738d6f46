// The Euler spline's columns (spline/euler_spline.hpp) kept in their files: read back a
// page at a time they give the samples written, a window of parts read from files and held
// in memory is written again octet for octet, the curve fitted from them is the one fitted
// from memory, and a damaged file is refused with its name and what is wrong.
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>

#include "fgmcal/core/paged.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/spline/euler_spline.hpp"

using namespace fgmcal;

namespace {

constexpr double kT0 = 2.1e9;  // TAI s since 1958 (2024)

// Selected samples of a segment: a field of 20–50 µT turning with a 5600 s orbit, attitude
// turning about a tilted axis, true angles (20″, −35″, 50″) and 0.1 nT noise; every 9th
// sample flagged (not selected).
std::vector<euler::VectorSample> segment(double t0, std::size_t n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 0.1);
  const double as = M_PI / 180.0 / 3600.0;
  const Eigen::Matrix3d eps = (Eigen::AngleAxisd(20 * as, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(-35 * as, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(50 * as, Eigen::Vector3d::UnitZ()))
                                  .toRotationMatrix();
  std::vector<euler::VectorSample> v(n);
  for (std::size_t i = 0; i < n; ++i) {
    auto& x = v[i];
    x.t = t0 + static_cast<double>(i);
    const double ph = 2 * M_PI * x.t / 5600.0;
    x.b_model_itrf = (35000.0 + 15000.0 * std::sin(2 * ph)) *
                     Eigen::Vector3d(std::cos(ph), std::sin(ph) * 0.6, 0.5 + 0.3 * std::sin(3 * ph)).normalized();
    x.dcm_asc_itrf = Eigen::AngleAxisd(0.3 * ph, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
    x.r_itrf_m = 6.82e6 * Eigen::Vector3d(std::cos(ph), std::sin(ph), 0.2).normalized();
    x.dst = -8.0 + 4.0 * std::sin(ph / 7.0);
    x.b_fgm = eps * (x.dcm_asc_itrf * x.b_model_itrf) + Eigen::Vector3d(g(rng), g(rng), g(rng));
    x.flags = i % 9 == 4 ? 1u : 0u;
  }
  return v;
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

}  // namespace

TEST(EulerColumns, ReadFromTheirFilesTheyAreTheSamplesWrittenAndFitTheSameCurve) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("fgmcal-eulercols-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  constexpr int kSegments = 4;
  constexpr std::size_t kPerSegment = 3 * paged::kPage + 77;  // pages and a part page per segment
  spline::EulerColumns mem(true, 0.27), window(true, 0.27);
  for (int s = 0; s < kSegments; ++s) {
    spline::EulerColumns seg(true, 0.27);
    seg.append_selected(segment(kT0 + s * 86400.0, kPerSegment, 10u + static_cast<unsigned>(s)));
    mem.append_selected(segment(kT0 + s * 86400.0, kPerSegment, 10u + static_cast<unsigned>(s)));
    const fs::path f = dir / ("seg" + std::to_string(s) + ".bin");
    seg.write(f.string(), 100 + s);
    long tag = -1;
    if (s == 2) {
      window.append(seg);  // one part held in memory among parts in files
    } else {
      window.append(spline::EulerColumns::read(f.string(), tag));
      EXPECT_EQ(tag, 100 + s);
    }
  }
  EXPECT_EQ(window.samples_in_memory(), mem.size() / kSegments);
  ASSERT_EQ(window.size(), mem.size());
  for (std::size_t i = mem.size(); i-- > 0;) {  // backwards: every page read again
    ASSERT_EQ(window.t(i), mem.t(i)) << i;
    ASSERT_EQ(window.a(i), mem.a(i)) << i;
    ASSERT_EQ(window.b(i), mem.b(i)) << i;
    ASSERT_EQ(window.g(i), mem.g(i)) << i;
  }
  // Written again, the window is the file of the same samples held in memory.
  window.write((dir / "window.bin").string(), 7);
  mem.write((dir / "mem.bin").string(), 7);
  EXPECT_EQ(slurp(dir / "window.bin"), slurp(dir / "mem.bin"));

  spline::EulerSplineOptions so;
  so.knot_spacing_days = 2.0;
  so.threads = 2;
  const double t1 = kT0 + (kSegments - 1) * 86400.0 + static_cast<double>(kPerSegment);
  const auto a = spline::estimate_euler_spline(mem, kT0, t1, so), b = spline::estimate_euler_spline(window, kT0, t1, so);
  ASSERT_TRUE(a.fit.usable) << a.fit.reason;
  EXPECT_EQ(a.fit.coefficients, b.fit.coefficients);
  EXPECT_EQ(a.fit.covariance, b.fit.covariance);
  EXPECT_EQ(a.correlation_time, b.correlation_time);

  // Damaged files: cut short, not such a file, times decreasing.
  const std::string good = slurp(dir / "mem.bin");
  auto put = [&](const std::string& name, const std::string& bytes) {
    std::ofstream(dir / name, std::ios::binary) << bytes;
    return (dir / name).string();
  };
  auto message = [](const std::string& path) {
    long tag = 0;
    try {
      (void)spline::EulerColumns::read(path, tag);
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string cut = put("cut.bin", good.substr(0, good.size() - 8));
  EXPECT_NE(message(cut).find(cut), std::string::npos);
  EXPECT_NE(message(cut).find("samples need"), std::string::npos) << message(cut);
  std::string junk = good;
  junk[0] = 'X';
  EXPECT_NE(message(put("junk.bin", junk)).find("not a file of Euler spline samples"), std::string::npos);
  std::string swapped = good;
  const std::size_t header = good.size() - mem.size() * (8 + 24 + 24 + 144);
  const std::size_t at = header + 8 * 20000;  // sample 20000's time, set before sample 19999's
  const double early = mem.t(19999) - 1.0;
  swapped.replace(at, 8, reinterpret_cast<const char*>(&early), 8);
  EXPECT_NE(message(put("swapped.bin", swapped)).find("sample times decrease at sample 20000"), std::string::npos)
      << message((dir / "swapped.bin").string());
  EXPECT_NE(message((dir / "missing.bin").string()).find("cannot be opened"), std::string::npos);
  fs::remove_all(dir);
}
