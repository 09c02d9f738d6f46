// Decoded telemetry as time series per instrument (see dataset.hpp).
#include "fgmcal/dataset/dataset.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <filesystem>

#include <sys/stat.h>

#include "fgmcal/core/memory.hpp"

namespace fgmcal::dataset {

void Dataset::add(const telemetry::Packet& p) {
  if (!(p.status() & telemetry::kStatusValid)) {
    ++status_invalid;
    return;
  }
  const double t = time::TaiTime::from_cuc(p.time).seconds_since_1958();
  std::visit(
      [&](const auto& v) {
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, telemetry::FgmPayload>) {
          fgm.push_back({t, v.f_raw_nT, v.t_sensor_degC, v.t_electronics_degC});
        } else if constexpr (std::is_same_v<T, telemetry::CdsmPayload>) {
          cdsm.push_back({t, v.f_nT});
        } else if constexpr (std::is_same_v<T, telemetry::AscPayload>) {
          asc.push_back({t, v.q_crf_to_asc});
        } else if constexpr (std::is_same_v<T, telemetry::GpsPayload>) {
          gps.push_back({t, v.r_itrf_m, v.v_itrf_m_s});
        } else if constexpr (std::is_same_v<T, telemetry::VfmPayload>) {
          vfm.push_back({t, v.b_vfm_nT});
        } else {
          hk.push_back({t, {v.solar_array_current_A, v.battery_current_A, v.mtq_dipole_Am2[0], v.mtq_dipole_Am2[1],
                            v.mtq_dipole_Am2[2]}});
        }
      },
      p.payload);
}

void Dataset::sort() {
  auto by_t = [](const auto& a, const auto& b) { return a.t < b.t; };
  auto s = [&](auto& v) {
    if (!std::is_sorted(v.begin(), v.end(), by_t)) std::stable_sort(v.begin(), v.end(), by_t);
  };
  s(fgm);
  s(cdsm);
  s(asc);
  s(gps);
  s(vfm);
  s(hk);
}

double day_start_tai(double mjd2000) {
  return time::TaiTime::from_mjd2000_utc(std::floor(mjd2000)).seconds_since_1958();
}

std::string utc_date(double tai_seconds) {
  const auto whole = static_cast<std::int64_t>(std::floor(tai_seconds));
  const time::UtcCalendar c = time::TaiTime::from_seconds(whole, tai_seconds - static_cast<double>(whole)).utc_calendar();
  char b[16];
  std::snprintf(b, sizeof b, "%04d-%02d-%02d", c.year, c.month, c.day);
  return b;
}

namespace {

// Room for as many samples of each kind as the files could hold (packet sizes of ICD §3),
// so that the series never regrow. Reserved pages that are never written cost no memory;
// beyond 1 GiB of files the series grow as they go.
void reserve_for(Dataset& d, const std::vector<std::string>& files, const LoadOptions& o) {
  const auto& keep = o.keep;
  std::uintmax_t octets = 0;
  for (const auto& f : files) {
    std::error_code ec;
    const auto n = std::filesystem::file_size(f, ec);
    if (!ec) octets += n;
  }
  if (octets > 0 && octets < (std::uintmax_t{1} << 30)) {
    if (keep[0]) memory::reserve(d.fgm, octets / 50);
    if (keep[1]) memory::reserve(d.cdsm, octets / 26);
    if (keep[2]) memory::reserve(d.asc, octets / 50);
    if (keep[3]) memory::reserve(d.gps, octets / 66);
    if (keep[4]) memory::reserve(d.vfm, octets / 42);
    if (keep[5]) memory::reserve(d.hk, octets / 38);
  }
}

}  // namespace

Dataset load(const std::vector<std::string>& paths, const LoadOptions& o) {
  Dataset d;
  reserve_for(d, telemetry::expand_paths(paths), o);
  const double lo = o.from_mjd2000 ? day_start_tai(*o.from_mjd2000) : -1e300;
  const double hi = o.to_mjd2000 ? day_start_tai(*o.to_mjd2000) : 1e300;
  telemetry::PacketReader reader(o.reader, [&](const telemetry::Packet& p) {
    const double t = static_cast<double>(p.time.coarse) + p.time.fine / 65536.0;
    if (t >= lo && t < hi && o.keep[static_cast<std::size_t>(telemetry::apid_index(p.apid))]) d.add(p);
  });
  telemetry::read_paths(paths, reader, {}, o.threads != 1);
  d.reader = reader.stats();
  d.sort();
  return d;
}

Dataset load_archive(const std::vector<std::string>& files, const LoadOptions& o) {
  Dataset d;
  reserve_for(d, files, o);
  const double lo = o.from_mjd2000 ? day_start_tai(*o.from_mjd2000) : -1e300;
  const double hi = o.to_mjd2000 ? day_start_tai(*o.to_mjd2000) : 1e300;
  std::vector<std::uint8_t> buf;
  telemetry::Packet p;
  for (const auto& path : files) {
    struct stat st{};
    if (::stat(path.c_str(), &st) == 0)
      d.archive_mtime_ns = std::max<std::int64_t>(d.archive_mtime_ns, static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1000000000 +
                                                                          st.st_mtim.tv_nsec);
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) throw std::runtime_error(path + ": cannot open the archive file");
    std::uint64_t base = 0;  // file offset of buf[0]
    std::size_t have = 0;
    buf.resize(std::size_t{1} << 20);
    for (;;) {
      const std::size_t got = std::fread(buf.data() + have, 1, buf.size() - have, f);
      have += got;
      std::size_t pos = 0;
      while (pos < have) {
        const auto r = telemetry::decode(std::span(buf.data() + pos, have - pos), p);
        if (r.status == telemetry::DecodeStatus::truncated && got > 0) break;  // the rest comes with the next read
        if (r.status == telemetry::DecodeStatus::truncated) {
          pos = have;  // the file's last octets: an append still being written (read again when it completes)
          break;
        }
        if (r.status != telemetry::DecodeStatus::ok) {
          std::fclose(f);
          throw std::runtime_error(path + ": octet " + std::to_string(base + pos) + " of the archive is not a valid packet (" +
                                   std::string(telemetry::status_name(r.status)) + ")");
        }
        const double t = static_cast<double>(p.time.coarse) + p.time.fine / 65536.0;
        if (t >= lo && t < hi && o.keep[static_cast<std::size_t>(telemetry::apid_index(p.apid))]) d.add(p);
        pos += r.octets;
      }
      if (got == 0) {
        d.archive_octets += base + pos;
        break;
      }
      std::memmove(buf.data(), buf.data() + pos, have - pos);
      base += pos;
      have -= pos;
      if (have == buf.size()) buf.resize(2 * buf.size());  // a packet longer than the buffer (never in ICD §3)
    }
    const bool failed = std::ferror(f) != 0;
    std::fclose(f);
    if (failed) throw std::runtime_error(path + ": read error in the archive file");
  }
  d.sort();
  return d;
}

}  // namespace fgmcal::dataset
