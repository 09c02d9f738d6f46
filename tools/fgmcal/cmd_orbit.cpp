// `fgmcal orbit-field`: a reference field model along a circular MSS-1-like
// orbit — Keplerian motion in the CRF, rotated to ITRF with IAU 2006/2000A —
// written as CSV with a summary. It exercises the time, frame and field-model
// libraries end to end.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <stdexcept>

#include "commands.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/geomag/field_model.hpp"

namespace fgmcal::cli {
namespace {

constexpr double kGm = 3.986004418e14;      //!< [m³/s²] Earth's GM (WGS84)
constexpr double kEarthRadiusM = 6378137.0;  //!< [m] WGS84 equatorial radius

struct OrbitArgs {
  std::string start = "2023-11-20";
  double hours = 24.0;
  double step_s = 10.0;
  double inclination_deg = 41.0;
  double altitude_km = 450.0;
  double raan_deg = 0.0;
  std::string models = "CHAOS-7.18_core.shc,CHAOS-7_static.shc";
  int nmax = 60;
  std::string out;
};

void run_orbit(const OrbitArgs& a) {
  using namespace frames;
  std::vector<std::string> paths;
  for (const auto& m : split_commas(a.models)) paths.push_back(resolve_model(m));
  const geomag::FieldModel model = geomag::FieldModel::load(paths);
  const time::TaiTime t0 = time::TaiTime::parse_iso_utc(a.start);
  if (!(a.step_s > 0.0) || !(a.hours > 0.0)) throw std::runtime_error("--hours and --step-s must be positive");
  const auto n = static_cast<std::size_t>(std::floor(a.hours * 3600.0 / a.step_s)) + 1;

  const double r = kEarthRadiusM + a.altitude_km * 1000.0;
  const double mean_motion = std::sqrt(kGm / (r * r * r));  // [rad/s]
  const double inc = a.inclination_deg * kDegToRad, raan = a.raan_deg * kDegToRad;
  std::vector<geomag::FieldPoint> pts(n);
  std::vector<time::TaiTime> times(n);
  for (std::size_t i = 0; i < n; ++i) {
    const time::TaiTime t = t0.plus_seconds(static_cast<double>(i) * a.step_s);
    const double u = mean_motion * static_cast<double>(i) * a.step_s;  // argument of latitude
    const Vec3 x_crf(r * (std::cos(u) * std::cos(raan) - std::sin(u) * std::cos(inc) * std::sin(raan)),
                     r * (std::cos(u) * std::sin(raan) + std::sin(u) * std::cos(inc) * std::cos(raan)),
                     r * std::sin(u) * std::sin(inc));
    const Spherical s = spherical_from_cartesian(dcm_itrf_from_crf(t) * x_crf);
    pts[i] = {t.mjd2000_utc(), s.r / 1000.0, s.theta, s.phi};
    times[i] = t;
  }
  std::vector<geomag::FieldRtp> b(n);
  geomag::EvalOptions o;
  o.nmax = a.nmax;
  const auto c0 = std::chrono::steady_clock::now();
  model.evaluate(pts, b, o);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - c0).count();

  double fmin = 1e30, fmax = 0.0, fsum = 0.0, latmin = 90.0, latmax = -90.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double f = std::sqrt(b[i].r * b[i].r + b[i].theta * b[i].theta + b[i].phi * b[i].phi);
    fmin = std::min(fmin, f);
    fmax = std::max(fmax, f);
    fsum += f;
    const double lat = 90.0 - pts[i].theta * kRadToDeg;
    latmin = std::min(latmin, lat);
    latmax = std::max(latmax, lat);
  }
  if (!a.out.empty()) {
    std::ofstream f(a.out);
    if (!f) throw std::runtime_error(a.out + ": cannot write");
    f << "time_utc,mjd2000,lat_deg,lon_deg,r_km,B_N,B_E,B_C,F\n";
    char line[256];
    for (std::size_t i = 0; i < n; ++i) {
      const double ff = std::sqrt(b[i].r * b[i].r + b[i].theta * b[i].theta + b[i].phi * b[i].phi);
      std::snprintf(line, sizeof line, "%s,%.8f,%.5f,%.5f,%.4f,%.4f,%.4f,%.4f,%.4f\n", times[i].iso_utc(3).c_str(),
                    pts[i].mjd2000, 90.0 - pts[i].theta * kRadToDeg, pts[i].phi * kRadToDeg, pts[i].r_km,
                    -b[i].theta, b[i].phi, -b[i].r, ff);
      f << line;
    }
  }
  std::printf("orbit: circular, inclination %.2f deg, altitude %.1f km, period %.2f min\n", a.inclination_deg,
              a.altitude_km, 2.0 * kPi / mean_motion / 60.0);
  std::printf("span: %s to %s, %zu points every %.3g s\n", times.front().iso_utc(0).c_str(),
              times.back().iso_utc(0).c_str(), n, a.step_s);
  std::printf("model: %s, degrees 1-%d\n", model.describe().c_str(), std::min(a.nmax, model.nmax(geomag::Source::internal)));
  std::printf("geocentric latitude: %.2f to %.2f deg\n", latmin, latmax);
  std::printf("|B|: min %.1f nT, max %.1f nT, mean %.1f nT\n", fmin, fmax, fsum / static_cast<double>(n));
  std::printf("synthesis: %.1f ms, %.0f points/s\n", secs * 1e3, static_cast<double>(n) / secs);
  if (!a.out.empty()) std::printf("written: %s\n", a.out.c_str());
}

}  // namespace

void register_orbit_field(CLI::App& app) {
  auto args = std::make_shared<OrbitArgs>();
  CLI::App* sub = app.add_subcommand("orbit-field", "Field model along a circular MSS-1-like orbit");
  sub->footer("Example: build/bin/fgmcal orbit-field --hours 2 --out /tmp/orbit.csv");
  sub->add_option("--start", args->start, "Start (ISO-8601 UTC)")->capture_default_str();
  sub->add_option("--hours", args->hours, "Duration [h]")->capture_default_str();
  sub->add_option("--step-s", args->step_s, "Sampling interval [s]")->capture_default_str();
  sub->add_option("--inclination-deg", args->inclination_deg, "Orbit inclination [deg]")->capture_default_str();
  sub->add_option("--altitude-km", args->altitude_km, "Altitude above the equatorial radius [km]")->capture_default_str();
  sub->add_option("--raan-deg", args->raan_deg, "Right ascension of the ascending node at the start [deg]")->capture_default_str();
  sub->add_option("--model", args->models, "Model files, comma-separated")->capture_default_str();
  sub->add_option("--nmax", args->nmax, "Highest degree")->capture_default_str();
  sub->add_option("--out", args->out, "CSV output file");
  sub->callback([args] { run_orbit(*args); });
}

}  // namespace fgmcal::cli
