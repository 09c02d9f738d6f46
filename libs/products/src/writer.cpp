// The daily calibrated product (see writer.hpp): CSV with the calibrated
// field in the FGM frame and in NEC, the model residuals, flags and the
// calibration version.
#include "fgmcal/products/writer.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <sstream>

#include "fgmcal/calib/daily.hpp"
#include "fgmcal/core/files.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/rotation.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/geomag/io.hpp"
#include "fgmcal/version.hpp"

namespace fgmcal::products {
namespace fs = std::filesystem;

Writer::Writer(const config::Config& c)
    : cfg_(c), pre_(auxdata::Preflight::read(c.paths.preflight)),
      model_(geomag::FieldModel::load(geomag::resolve_models(c.euler.models, c.paths.models))) {
  fs::create_directories(c.paths.products);
}

std::string Writer::path(const std::string& date) const {
  return (fs::path(cfg_.paths.products) / ("MSS1A_FGM_CAL_" + date + ".csv")).string();
}

std::vector<DueDay> Writer::plan(store::Store& s, const std::string& from, const std::string& to) const {
  const auto segs = s.euler_segments();
  std::map<std::string, long> have;
  for (const auto& p : s.products(from, to)) have[p.date] = p.calibration_version;
  std::vector<DueDay> due;
  for (const auto& day : s.scalar_days(from, to)) {
    if (!day.record.value("usable", false)) continue;
    // The usable Euler segment holding the day.
    const store::EulerRecord* seg = nullptr;
    for (const auto& e : segs) {
      const euler::SegmentSummary sum = euler::read_segment_record(e.record);
      if (e.start_utc.substr(0, 10) <= day.date && day.date < e.end_utc.substr(0, 10) && sum.usable) seg = &e;
    }
    if (!seg) continue;
    const long version = s.calibration_version(day.date, day.computed_utc, seg->start_utc, seg->computed_utc);
    const auto it = have.find(day.date);
    if (it != have.end() && it->second == version) continue;
    due.push_back({day, *seg, version});
  }
  return due;
}

store::ProductRecord Writer::write(store::Store& s, const DueDay& d) const {
  const std::string& date = d.scalar.date;
  const auto data = dataset::load({cfg_.archive_file(date)});
  const auto scalar = calib::parameters_by_day(nlohmann::json::array({d.scalar.record}));
  auxdata::GeomagneticIndices idx;
  idx.add_folder(cfg_.paths.indices);
  euler::GeometryStats st;
  euler::GeometryOptions go;
  go.model_nmax = cfg_.euler.model_nmax;
  const double t0 = time::TaiTime::parse_iso_utc(date).seconds_since_1958();
  const auto samples = euler::build_samples(data, scalar, pre_, model_, idx, t0, t0 + 86400.0, go, st);
  const euler::SegmentSummary seg = euler::read_segment_record(d.segment.record);
  const euler::Mat3 R = rotation::dcm_from_euler323_deg(seg.euler_deg);
  std::ostringstream out;
  out << "# MSS-1A FGM calibrated data, " << date << "; calibration version " << d.calibration_version << " (scalar "
      << d.scalar.computed_utc << ", Euler segment " << d.segment.start_utc << " computed " << d.segment.computed_utc
      << "), " << kSoftware << "\n";
  out << "time_utc,mjd2000,lat_deg,lon_deg,r_km,B_FGM_1,B_FGM_2,B_FGM_3,B_N,B_E,B_C,F,dB_N,dB_E,dB_C,flags,calibration_version\n";
  char line[512];
  for (const auto& x : samples) {
    const frames::Spherical sp = frames::spherical_from_cartesian(x.r_itrf_m);
    const euler::Mat3 nec = frames::dcm_nec_from_itrf(sp);
    const euler::Vec3 b = nec * (x.dcm_asc_itrf.transpose() * (R.transpose() * x.b_fgm));
    const euler::Vec3 m = nec * x.b_model_itrf;
    const auto w = static_cast<std::int64_t>(std::floor(x.t));
    std::snprintf(line, sizeof line, "%s,%.8f,%.5f,%.5f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%u,%ld\n",
                  time::TaiTime::from_seconds(w, x.t - static_cast<double>(w)).iso_utc(3).c_str(), x.mjd2000,
                  90.0 - sp.theta * frames::kRadToDeg, sp.phi * frames::kRadToDeg, sp.r / 1000.0, x.b_fgm.x(),
                  x.b_fgm.y(), x.b_fgm.z(), b.x(), b.y(), b.z(), x.b_fgm.norm(), b.x() - m.x(), b.y() - m.y(),
                  b.z() - m.z(), x.flags, d.calibration_version);
    out << line;
  }
  const std::string file = path(date);
  files::write_atomic(file, out.str());  // the product appears whole or not at all
  const store::ProductRecord rec{date, file, d.calibration_version, static_cast<long>(samples.size()), ""};
  s.put_product(rec);
  return rec;
}

}  // namespace fgmcal::products
