// Decoded telemetry as time series per instrument, for the estimators.
//
// A Dataset holds the valid samples of each APID, sorted by time, with times
// as TAI seconds since 1958 (double: 0.5 µs resolution, enough for any
// pairing here). It is filled from packet files through the streaming
// reader (ICD §3) and can be restricted to a UTC period; samples whose
// status bit 0 is clear are kept out and counted.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "fgmcal/core/time.hpp"
#include "fgmcal/telemetry/reader.hpp"

namespace fgmcal::dataset {

struct FgmSample {
  double t;                        //!< [s] TAI since 1958
  std::array<double, 3> f_raw_nT;  //!< raw sensor axes
  float t_sensor_degC, t_electronics_degC;
};
struct CdsmSample {
  double t;
  double f_nT;
};
struct AscSample {
  double t;
  std::array<double, 4> q;  //!< CRF → ASC, scalar first
};
struct GpsSample {
  double t;
  std::array<double, 3> r_itrf_m, v_itrf_m_s;
};
struct VfmSample {
  double t;
  std::array<double, 3> b_vfm_nT;
};
struct HkSample {
  double t;
  std::array<double, 5> values;  //!< solar-array A, battery A, magnetorquer dipole x, y, z A·m²
};

struct Dataset {
  std::vector<FgmSample> fgm;
  std::vector<CdsmSample> cdsm;
  std::vector<AscSample> asc;
  std::vector<GpsSample> gps;
  std::vector<VfmSample> vfm;
  std::vector<HkSample> hk;
  telemetry::ReaderStats reader;
  std::size_t status_invalid = 0;  ///< samples of the kept series dropped for a clear status bit 0
  /// load_archive: the octets of the files read, and the newest modification time of those files
  /// taken before they were read [ns since 1970] (an append-only archive file named by both: the
  /// geometry cache's key).
  std::uint64_t archive_octets = 0;
  std::int64_t archive_mtime_ns = 0;

  /// Appends one packet's sample (valid status only).
  void add(const telemetry::Packet& p);
  /// Sorts every series by time (after late packets).
  void sort();
};

/// Series to keep, by APID in the order of telemetry::kAllApids (FGM, CDSM, ASC, GPS, VFM, HK).
using Series = std::array<bool, 6>;
inline constexpr Series kAllSeries{true, true, true, true, true, true};
inline constexpr Series kScalarSeries{true, true, false, false, false, true};  ///< the scalar calibration: FGM, CDSM, HK
inline constexpr Series kVectorSeries{true, false, true, true, true, true};    ///< the Euler angles: all but CDSM

struct LoadOptions {
  std::optional<double> from_mjd2000, to_mjd2000;  ///< keep [from, to) only (UTC days)
  /// The series kept; the reader still checks and counts every packet of the others.
  Series keep = kAllSeries;
  telemetry::ReaderOptions reader;
  /// load(): 1 reads on the calling thread alone; any other value frames the octets on a
  /// second thread (the same dataset, PacketReader::feed_files).
  int threads = 0;
};
inline LoadOptions keeping(const Series& s) {
  LoadOptions o;
  o.keep = s;
  return o;
}

/// Reads packet files or folders into a dataset.
Dataset load(const std::vector<std::string>& paths, const LoadOptions& options = {});

/// Reads the pipeline's archive files (written by the ingest service: every packet CRC-valid,
/// unique and plausible in time, one UTC day per file) without the stream reader's
/// duplicate index, re-ordering and time checks, which ingest has applied: the same
/// dataset as load() gives on them, in less time. Every packet's CRC and format are still
/// checked: a damaged archive throws, naming the file and the octet. An incomplete packet at
/// a file's end (an append in progress) is left for the next read. `options.reader` is unused.
Dataset load_archive(const std::vector<std::string>& files, const LoadOptions& options = {});

/// Index of the first sample with t ≥ x in a time-sorted series.
template <class S>
std::size_t lower_index(const std::vector<S>& v, double x) {
  std::size_t lo = 0, hi = v.size();
  while (lo < hi) {
    const std::size_t mid = (lo + hi) / 2;
    if (v[mid].t < x) lo = mid + 1; else hi = mid;
  }
  return lo;
}

/// Nominal cadence of a series [s]: the median interval of its first samples.
template <class S>
double cadence(const std::vector<S>& v) {
  std::vector<double> dt;
  for (std::size_t i = 1; i < v.size() && i < 2000; ++i)
    if (v[i].t > v[i - 1].t) dt.push_back(v[i].t - v[i - 1].t);
  if (dt.empty()) return 1.0;
  std::nth_element(dt.begin(), dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2), dt.end());
  return dt[dt.size() / 2];
}

/// TAI seconds since 1958 of 00:00 UTC of the day holding an MJD2000.
double day_start_tai(double mjd2000);
/// UTC date (YYYY-MM-DD) of a TAI time in seconds since 1958.
std::string utc_date(double tai_seconds);

}  // namespace fgmcal::dataset
