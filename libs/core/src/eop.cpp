// IERS Earth orientation parameters (finals2000A): reading and interpolation.
#include "fgmcal/core/eop.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <stdexcept>
#include <string_view>
#include "fgmcal/core/frames.hpp"

namespace fgmcal::time {
namespace {

constexpr double kArcsecToRad = frames::kDegToRad / 3600.0;

// Parses columns [first, last] (1-based, inclusive) as a real; false when blank.
bool field(std::string_view line, std::size_t first, std::size_t last, double& out) {
  if (line.size() < first) return false;
  std::string_view f = line.substr(first - 1, std::min(last, line.size()) - (first - 1));
  while (!f.empty() && f.front() == ' ') f.remove_prefix(1);
  while (!f.empty() && f.back() == ' ') f.remove_suffix(1);
  if (f.empty()) return false;
  if (f.front() == '+') f.remove_prefix(1);
  const auto r = std::from_chars(f.data(), f.data() + f.size(), out);
  if (r.ec != std::errc{} || r.ptr != f.data() + f.size()) {
    throw std::invalid_argument("columns " + std::to_string(first) + "-" + std::to_string(last) +
                                " are not a number: '" + std::string(f) + "'");
  }
  return true;
}

}  // namespace

EopTable EopTable::read_finals2000a(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open EOP file");
  std::vector<Row> rows;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    try {
      double mjd = 0.0, x = 0.0, y = 0.0, dut1 = 0.0;
      if (!field(line, 8, 15, mjd)) throw std::invalid_argument("no MJD in columns 8-15");
      // Rows beyond the prediction horizon have blank polar motion / UT1: stop using them.
      if (!field(line, 19, 27, x) || !field(line, 38, 46, y) || !field(line, 59, 68, dut1)) continue;
      rows.push_back({mjd, {dut1, x * kArcsecToRad, y * kArcsecToRad}});
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(path + ":" + std::to_string(lineno) + ": " + e.what());
    }
  }
  if (rows.empty()) throw std::runtime_error(path + ": no EOP rows (expected IERS finals2000A format)");
  return from_rows(std::move(rows));
}

EopTable EopTable::from_rows(std::vector<Row> rows) {
  std::sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) { return a.mjd < b.mjd; });
  EopTable t;
  t.rows_ = std::move(rows);
  return t;
}

EopValue EopTable::at_mjd_utc(double mjd) const {
  if (rows_.empty()) return {};
  if (mjd <= rows_.front().mjd) return rows_.front().value;
  if (mjd >= rows_.back().mjd) return rows_.back().value;
  const auto hi = std::upper_bound(rows_.begin(), rows_.end(), mjd,
                                   [](double v, const Row& r) { return v < r.mjd; });
  const Row& b = *hi;
  const Row& a = *(hi - 1);
  const double w = (mjd - a.mjd) / (b.mjd - a.mjd);
  double d_dut1 = b.value.dut1_s - a.value.dut1_s;
  // A leap second between the rows makes UT1 − UTC jump by ±1 s: interpolate across it.
  if (std::abs(d_dut1) > 0.5) d_dut1 -= std::copysign(1.0, d_dut1);
  const double dut1 = a.value.dut1_s + w * d_dut1;
  return {dut1, a.value.xp_rad + w * (b.value.xp_rad - a.value.xp_rad),
          a.value.yp_rad + w * (b.value.yp_rad - a.value.yp_rad)};
}

}  // namespace fgmcal::time
