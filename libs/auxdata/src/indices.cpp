// Geomagnetic index files (GFZ Kp in both layouts, WDC Dst, OMNI2): readers
// that name the file and line of every problem, writers, and interpolation.
#include "fgmcal/auxdata/indices.hpp"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string_view>

#include "fgmcal/core/text.hpp"
#include "fgmcal/core/time.hpp"

namespace fgmcal::auxdata {
namespace {

using text::split_ws;
bool num(std::string_view s, double& v) { return text::parse_double(s, v); }

bool inum(std::string_view s, int& v) {
  double d = 0.0;
  if (!num(s, d) || d != std::floor(d)) return false;
  v = static_cast<int>(d);
  return true;
}

double file_mtime(const std::string& path) {
  std::error_code ec;
  const auto t = std::filesystem::last_write_time(path, ec);
  if (ec) return 0.0;
  return std::chrono::duration<double>(t.time_since_epoch()).count();
}

// An index file is read whole as lines (its format is recognised from them): bounded, so that
// memory stays a small multiple of what a real file needs (a year of OMNI2 hourly rows is 3 MB).
constexpr std::uintmax_t kMaxIndexFileOctets = std::uintmax_t{256} << 20;

std::vector<std::string> read_lines(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw IndexFileError(path + ": cannot open index file");
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (!ec && size > kMaxIndexFileOctets)
    throw IndexFileError(path + ": " + std::to_string(size) + " octets, more than an index file holds (at most " +
                         std::to_string(kMaxIndexFileOctets) + ")");
  std::vector<std::string> lines;
  std::string l;
  while (std::getline(in, l)) {
    if (!l.empty() && l.back() == '\r') l.pop_back();
    lines.push_back(std::move(l));
  }
  return lines;
}

bool blank_or_comment(const std::string& l) {
  const auto f = l.find_first_not_of(" \t");
  return f == std::string::npos || l[f] == '#';
}

IndexFormat sniff(const std::vector<std::string>& lines) {
  for (const auto& l : lines) {
    if (blank_or_comment(l)) continue;
    if (l.rfind("DST", 0) == 0) return IndexFormat::wdc_dst;
    const auto w = split_ws(l);
    double y = 0.0;
    if (w.empty() || !num(w[0], y)) return IndexFormat::unknown;
    if (w.size() == 10) return IndexFormat::gfz_kp_3hourly;
    if (w.size() == 28) return IndexFormat::gfz_kp_daily;
    if (w.size() >= 48 && y >= 1963 && y <= 2200) return IndexFormat::omni2;
    return IndexFormat::unknown;
  }
  return IndexFormat::unknown;
}

std::string where(const std::string& path, std::size_t line) { return path + ":" + std::to_string(line + 1) + ": "; }

constexpr double kMjd2000Of1932 = -24837.0;  // 1932-01-01, the GFZ day count origin

}  // namespace

const char* format_name(IndexFormat f) {
  switch (f) {
    case IndexFormat::gfz_kp_3hourly: return "GFZ Kp (three-hourly rows)";
    case IndexFormat::gfz_kp_daily: return "GFZ Kp (daily rows)";
    case IndexFormat::wdc_dst: return "Kyoto WDC Dst";
    case IndexFormat::omni2: return "OMNI2 hourly";
    case IndexFormat::unknown: return "unknown";
  }
  return "unknown";
}

int ap_from_kp(double kp) {
  static constexpr int table[28] = {0,  2,  3,  4,  5,  6,  7,   9,   12,  15,  18,  22,  27,  32,
                                    39, 48, 56, 67, 80, 94, 111, 132, 154, 179, 207, 236, 300, 400};
  if (!std::isfinite(kp) || kp < 0.0) return -1;
  const int k = std::clamp(static_cast<int>(std::lround(kp * 3.0)), 0, 27);
  return table[k];
}

std::int64_t GeomagneticIndices::kp_key(double t) { return static_cast<std::int64_t>(std::floor(t * 8.0 + 1e-9)); }
std::int64_t GeomagneticIndices::hour_key(double t) { return static_cast<std::int64_t>(std::floor(t * 24.0 + 1e-9)); }

void GeomagneticIndices::put(Table& t, std::int64_t key, double value, int version, double file_time) {
  const Entry e{value, version, file_time, order_++};
  auto it = t.find(key);
  if (it == t.end()) {
    t.emplace(key, e);
    return;
  }
  const Entry& o = it->second;
  // Later version wins; then the newer file; then the later load.
  if (std::tie(e.version, e.file_time, e.order) > std::tie(o.version, o.file_time, o.order)) it->second = e;
}

double GeomagneticIndices::get(const Table& t, std::int64_t key) {
  const auto it = t.find(key);
  return it == t.end() ? kMissing : it->second.value;
}

void GeomagneticIndices::set_kp(double t, double kp, int version) { put(kp_, kp_key(t), kp, version, 0.0); }
void GeomagneticIndices::set_dst(double t, double v, int version) { put(dst_, hour_key(t), v, version, 0.0); }
void GeomagneticIndices::set_imf_by(double t, double v, int version) { put(by_, hour_key(t), v, version, 0.0); }

double GeomagneticIndices::kp(double t) const { return get(kp_, kp_key(t)); }
double GeomagneticIndices::dst_hourly(double t) const { return get(dst_, hour_key(t)); }
double GeomagneticIndices::imf_by(double t) const { return get(by_, hour_key(t)); }

double GeomagneticIndices::dst(double t) const {
  const double c = t * 24.0 - 0.5;  // hours since the first hour centre
  const double h0 = std::floor(c);
  const double w = c - h0;
  const double a = get(dst_, static_cast<std::int64_t>(h0)), b = get(dst_, static_cast<std::int64_t>(h0) + 1);
  return a + w * (b - a);  // NaN when either is missing
}

double GeomagneticIndices::ddst_dt(double t) const {
  const std::int64_t h = hour_key(t);
  return get(dst_, h) - get(dst_, h - 1);
}

IndexLoadReport GeomagneticIndices::add_file(const std::string& path) {
  const auto lines = read_lines(path);
  const double ft = file_mtime(path);
  switch (sniff(lines)) {
    case IndexFormat::gfz_kp_3hourly:
    case IndexFormat::gfz_kp_daily: return read_gfz(path, lines, ft);
    case IndexFormat::wdc_dst: return read_wdc(path, lines, ft);
    case IndexFormat::omni2: return read_omni2(path, lines, ft);
    case IndexFormat::unknown: break;
  }
  throw IndexFileError(path + ": not a GFZ Kp, Kyoto WDC Dst or OMNI2 file (recognised by content)");
}

std::vector<IndexLoadReport> GeomagneticIndices::add_folder(const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw IndexFileError(dir + ": not a folder");
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_regular_file()) files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  std::vector<IndexLoadReport> out;
  for (const auto& f : files) {
    try {
      out.push_back(add_file(f));
    } catch (const IndexFileError& e) {
      IndexLoadReport r;
      r.path = f;
      r.problem(e.what());
      out.push_back(std::move(r));
    }
  }
  return out;
}

IndexLoadReport GeomagneticIndices::read_gfz(const std::string& path, const std::vector<std::string>& lines,
                                             double ft) {
  IndexLoadReport r{path, IndexFormat::unknown, 0, {}};
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (blank_or_comment(lines[i])) continue;
    const auto w = split_ws(lines[i]);
    int y = 0, m = 0, d = 0, def = 0;
    if (w.size() == 10) {
      r.format = IndexFormat::gfz_kp_3hourly;
      double hh = 0.0, kp = 0.0;
      if (!inum(w[0], y) || !inum(w[1], m) || !inum(w[2], d) || !num(w[3], hh) || !num(w[7], kp) || !inum(w[9], def)) {
        r.problem(where(path, i) + "malformed three-hourly Kp row");
        continue;
      }
      try {
        const double t = time::mjd2000_from_date(y, m, d) + hh / 24.0;
        put(kp_, kp_key(t), kp < 0.0 ? kMissing : kp, def, ft);
        ++r.values;
      } catch (const std::exception& e) {
        r.problem(where(path, i) + e.what());
      }
    } else if (w.size() == 28) {
      r.format = IndexFormat::gfz_kp_daily;
      if (!inum(w[0], y) || !inum(w[1], m) || !inum(w[2], d) || !inum(w[27], def)) {
        r.problem(where(path, i) + "malformed daily Kp row");
        continue;
      }
      try {
        const double day = time::mjd2000_from_date(y, m, d);
        for (int k = 0; k < 8; ++k) {
          double kp = 0.0;
          if (!num(w[7 + k], kp)) throw std::invalid_argument("Kp" + std::to_string(k + 1) + " is not a number");
          put(kp_, kp_key(day + k / 8.0), kp < 0.0 ? kMissing : kp, def, ft);
          ++r.values;
        }
      } catch (const std::exception& e) {
        r.problem(where(path, i) + e.what());
      }
    } else {
      r.problem(where(path, i) + "expected 10 (three-hourly) or 28 (daily) fields, found " +
                           std::to_string(w.size()));
    }
  }
  return r;
}

IndexLoadReport GeomagneticIndices::read_wdc(const std::string& path, const std::vector<std::string>& lines,
                                             double ft) {
  IndexLoadReport r{path, IndexFormat::wdc_dst, 0, {}};
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string& l = lines[i];
    if (blank_or_comment(l)) continue;
    auto col = [&](int first, int last) { return std::string_view(l).substr(first - 1, last - first + 1); };
    if (l.size() < 116 || l.rfind("DST", 0) != 0 || l[7] != '*' || l[12] != 'X') {
      r.problem(where(path, i) + "not a 120-column WDC Dst line (DST, '*' in column 8, 'X' in 13)");
      continue;
    }
    int yy = 0, mm = 0, dd = 0, cc = 0, version = 0, base = 0;
    if (!inum(col(4, 5), yy) || !inum(col(6, 7), mm) || !inum(col(9, 10), dd) || !inum(col(14, 14), version) ||
        !inum(col(17, 20), base)) {
      r.problem(where(path, i) + "bad date, version or base field");
      continue;
    }
    // Columns 15-16: first two digits of the year; blank in old files (19xx).
    if (!inum(col(15, 16), cc)) cc = 19;
    const bool realtime = col(11, 12) == "RR";
    try {
      const double day = time::mjd2000_from_date(cc * 100 + yy, mm, dd);
      for (int h = 0; h < 24; ++h) {
        int v = 0;
        const auto f = col(21 + 4 * h, 24 + 4 * h);
        if (!inum(f, v)) throw std::invalid_argument("hour " + std::to_string(h) + " value '" + std::string(f) + "' is not a number");
        // Final values outrank real-time ones of the same version digit.
        put(dst_, hour_key(day + (h + 0.5) / 24.0), v == 9999 ? kMissing : base * 100.0 + v,
            2 * version + (realtime ? 0 : 1), ft);
        ++r.values;
      }
    } catch (const std::exception& e) {
      r.problem(where(path, i) + e.what());
    }
  }
  return r;
}

IndexLoadReport GeomagneticIndices::read_omni2(const std::string& path, const std::vector<std::string>& lines,
                                               double ft) {
  IndexLoadReport r{path, IndexFormat::omni2, 0, {}};
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (blank_or_comment(lines[i])) continue;
    const auto w = split_ws(lines[i]);
    int y = 0, doy = 0, hr = 0;
    double by = 0.0;
    if (w.size() < 16 || !inum(w[0], y) || !inum(w[1], doy) || !inum(w[2], hr) || !num(w[15], by) || doy < 1 ||
        doy > 366 || hr < 0 || hr > 23) {
      r.problem(where(path, i) + "malformed OMNI2 row (year, day of year, hour, By GSM in word 16)");
      continue;
    }
    try {
      const double t = time::mjd2000_from_date(y, 1, 1) + (doy - 1) + (hr + 0.5) / 24.0;
      put(by_, hour_key(t), std::abs(by) >= 999.0 ? kMissing : by, 0, ft);
      ++r.values;
    } catch (const std::exception& e) {
      r.problem(where(path, i) + e.what());
    }
  }
  return r;
}

void GeomagneticIndices::write_kp_gfz_3hourly(const std::string& path, double first_day, int days) const {
  std::ofstream out(path);
  if (!out) throw IndexFileError(path + ": cannot write");
  out << "# Kp and ap, three-hourly, in the layout of GFZ's Kp_ap_since_1932.txt\n"
         "#YYY MM DD hh.h hh._m        days      days_m     Kp   ap D\n";
  char buf[128];
  for (int d = 0; d < days; ++d) {
    const double day = std::floor(first_day) + d;
    const time::UtcCalendar c = time::calendar_from_mjd2000(day);
    for (int k = 0; k < 8; ++k) {
      const double t = day + k / 8.0;
      const double kp = this->kp(t);
      const double days1932 = t - kMjd2000Of1932;
      std::snprintf(buf, sizeof buf, "%04d %02d %02d %04.1f %05.2f %11.5f %11.5f %6.3f %4d %d\n", c.year, c.month, c.day,
                    3.0 * k, 3.0 * k + 1.5, days1932, days1932 + 1.0 / 16.0, std::isfinite(kp) ? kp : -1.0,
                    ap_from_kp(kp), 1);
      out << buf;
    }
  }
}

void GeomagneticIndices::write_dst_wdc(const std::string& path, int year, int month, int version, bool realtime) const {
  std::ofstream out(path);
  if (!out) throw IndexFileError(path + ": cannot write");
  const double first = time::mjd2000_from_date(year, month, 1);
  const double next = month == 12 ? time::mjd2000_from_date(year + 1, 1, 1) : time::mjd2000_from_date(year, month + 1, 1);
  char buf[160];
  for (double day = first; day < next; day += 1.0) {
    const time::UtcCalendar c = time::calendar_from_mjd2000(day);
    std::string line;
    std::snprintf(buf, sizeof buf, "DST%02d%02d*%02d%sX%d%02d%4d", year % 100, month, c.day, realtime ? "RR" : "  ",
                  version % 10, year / 100, 0);
    line = buf;
    double sum = 0.0;
    int n = 0;
    for (int h = 0; h < 24; ++h) {
      const double v = dst_hourly(day + (h + 0.5) / 24.0);
      const long iv = std::isfinite(v) ? std::lround(v) : 9999;
      if (std::isfinite(v)) {
        sum += static_cast<double>(iv);
        ++n;
      }
      std::snprintf(buf, sizeof buf, "%4ld", std::clamp(iv, -999L, 9999L));
      line += buf;
    }
    std::snprintf(buf, sizeof buf, "%4ld", n ? std::lround(sum / n) : 9999L);
    line += buf;
    out << line << "\n";
  }
}

void GeomagneticIndices::write_omni2(const std::string& path, double first_hour, int hours) const {
  std::ofstream out(path);
  if (!out) throw IndexFileError(path + ": cannot write");
  char buf[512];
  for (int k = 0; k < hours; ++k) {
    const double t = std::floor(first_hour * 24.0 + 1e-9) / 24.0 + (k + 0.5) / 24.0;
    const time::UtcCalendar c = time::calendar_from_mjd2000(t);
    const int doy = static_cast<int>(std::floor(t - time::mjd2000_from_date(c.year, 1, 1))) + 1;
    const double by = imf_by(t), kp = this->kp(t), dst = dst_hourly(t);
    // Fortran layout of OMNI2: (2I4,I3,I5,2I3,2I4,14F6.1,F9.0,F6.1,F6.0,2F6.1,F6.3,F6.2,F9.0,F6.1,F6.0,
    // 2F6.1,F6.3,2F7.2,F6.1,I3,I4,I6,I5,F10.2,5F9.2,I3,I4,2F6.1,2I6,F5.1); fill values where we have no data.
    std::string l;
    std::snprintf(buf, sizeof buf, "%4d%4d%3d%5d%3d%3d%4d%4d", c.year, doy, c.hour, 9999, 99, 99, 999, 999);
    l += buf;
    for (int w = 9; w <= 22; ++w) {
      std::snprintf(buf, sizeof buf, "%6.1f", w == 16 && std::isfinite(by) ? by : 999.9);
      l += buf;
    }
    std::snprintf(buf, sizeof buf, "%9.0f%6.1f%6.0f%6.1f%6.1f%6.3f%6.2f%9.0f%6.1f%6.0f%6.1f%6.1f%6.3f%7.2f%7.2f%6.1f",
                  9999999., 999.9, 9999., 999.9, 999.9, 9.999, 99.99, 9999999., 999.9, 9999., 999.9, 999.9, 9.999,
                  999.99, 999.99, 999.9);
    l += buf;
    std::snprintf(buf, sizeof buf, "%3d%4d%6ld%5d%10.2f%9.2f%9.2f%9.2f%9.2f%9.2f%3d%4d%6.1f%6.1f%6d%6d%5.1f",
                  std::isfinite(kp) ? static_cast<int>(std::lround(kp * 10.0)) : 99, 999,
                  std::isfinite(dst) ? std::lround(dst) : 99999L, 9999, 999999.99, 99999.99, 99999.99, 99999.99,
                  99999.99, 99999.99, 0, ap_from_kp(kp) < 0 ? 999 : ap_from_kp(kp), 999.9, 999.9, 99999, 99999, 99.9);
    l += buf;
    out << l << "\n";
  }
}

}  // namespace fgmcal::auxdata
