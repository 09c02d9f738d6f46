// Swarm data as VirES CSV: reading (every field checked, errors name the line) and writing.
#include "fgmcal/auxdata/swarm.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <string_view>

#include "fgmcal/core/text.hpp"
#include "fgmcal/core/time.hpp"

namespace fgmcal::auxdata {
namespace {

double number(std::string_view s, const std::string& where, const char* what) {
  s = text::trim(s);
  if (s == "nan" || s == "NaN" || s.empty()) return std::numeric_limits<double>::quiet_NaN();
  double v = 0.0;
  if (!text::parse_double(s, v)) throw SwarmFileError(where + std::string(what) + " '" + std::string(s) + "' is not a number");
  return v;
}

}  // namespace

std::vector<SwarmRecord> read_vires_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw SwarmFileError(path + ": cannot open Swarm CSV file");
  std::string line;
  std::size_t no = 0;
  int c_sc = -1, c_t = -1, c_lat = -1, c_lon = -1, c_r = -1, c_f = -1, c_b = -1;
  std::size_t ncols = 0;
  while (std::getline(in, line)) {
    ++no;
    if (line.empty() || line[0] == '#') continue;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const auto h = text::split_csv(line);
    ncols = h.size();
    for (std::size_t i = 0; i < h.size(); ++i) {
      const auto n = h[i];
      const int k = static_cast<int>(i);
      if (n == "Spacecraft") c_sc = k;
      else if (n == "Timestamp") c_t = k;
      else if (n == "Latitude") c_lat = k;
      else if (n == "Longitude") c_lon = k;
      else if (n == "Radius") c_r = k;
      else if (n == "F") c_f = k;
      else if (n == "B_NEC") c_b = k;
    }
    break;
  }
  if (c_t < 0 || c_lat < 0 || c_lon < 0 || c_r < 0 || (c_f < 0 && c_b < 0)) {
    throw SwarmFileError(path + ":" + std::to_string(no) +
                         ": header must name Timestamp, Latitude, Longitude, Radius and F and/or B_NEC");
  }
  std::vector<SwarmRecord> out;
  while (std::getline(in, line)) {
    ++no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const std::string where = path + ":" + std::to_string(no) + ": ";
    const auto f = text::split_csv(line);
    if (f.size() != ncols) {
      throw SwarmFileError(where + "expected " + std::to_string(ncols) + " fields, found " + std::to_string(f.size()));
    }
    SwarmRecord r;
    if (c_sc >= 0) r.spacecraft = std::string(f[c_sc]);
    try {
      r.mjd2000 = time::TaiTime::parse_iso_utc(f[c_t]).mjd2000_utc();
    } catch (const std::invalid_argument& e) {
      throw SwarmFileError(where + e.what());
    }
    r.latitude_deg = number(f[c_lat], where, "Latitude");
    r.longitude_deg = number(f[c_lon], where, "Longitude");
    r.radius_m = number(f[c_r], where, "Radius");
    if (!(std::abs(r.latitude_deg) <= 90.0) || !(r.radius_m > 6.0e6 && r.radius_m < 1.0e7)) {
      throw SwarmFileError(where + "position out of range (latitude within ±90°, radius in metres)");
    }
    r.f_nT = c_f >= 0 ? number(f[c_f], where, "F") : std::numeric_limits<double>::quiet_NaN();
    r.b_nec_nT.fill(std::numeric_limits<double>::quiet_NaN());
    if (c_b >= 0) {
      std::string_view b = f[c_b];
      if (b.size() < 2 || b.front() != '{' || b.back() != '}') throw SwarmFileError(where + "B_NEC must be {N;E;C}");
      b = b.substr(1, b.size() - 2);
      for (int k = 0; k < 3; ++k) {
        const auto semi = b.find(';');
        if ((k < 2) != (semi != std::string_view::npos)) throw SwarmFileError(where + "B_NEC must have 3 components");
        r.b_nec_nT[k] = number(b.substr(0, semi), where, "B_NEC component");
        if (semi != std::string_view::npos) b.remove_prefix(semi + 1);
      }
    }
    out.push_back(std::move(r));
  }
  return out;
}

void write_vires_csv(const std::string& path, const std::vector<SwarmRecord>& records) {
  std::ofstream out(path);
  if (!out) throw SwarmFileError(path + ": cannot write");
  out << "Spacecraft,Timestamp,Latitude,Longitude,Radius,F,B_NEC\n";
  char buf[256];
  for (const auto& r : records) {
    const std::string t = time::TaiTime::from_mjd2000_utc(r.mjd2000).iso_utc(3);
    std::snprintf(buf, sizeof buf, "%s,%s,%.7f,%.6f,%.2f,%.4f,{%.4f;%.4f;%.4f}\n", r.spacecraft.c_str(), t.c_str(),
                  r.latitude_deg, r.longitude_deg, r.radius_m, r.f_nT, r.b_nec_nT[0], r.b_nec_nT[1], r.b_nec_nT[2]);
    out << buf;
  }
}

}  // namespace fgmcal::auxdata
