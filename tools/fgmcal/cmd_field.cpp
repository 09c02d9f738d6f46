// `fgmcal field` and `fgmcal spectrum`: evaluate field models at points and
// print their Lowes–Mauersberger spectra.
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <stdexcept>
#include <string_view>

#include "commands.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/text.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/geomag/io.hpp"

namespace fgmcal::cli {
namespace {

using frames::kDegToRad;

double parse_number(std::string_view s, const std::string& where) {
  double v = 0.0;
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec != std::errc{} || r.ptr != s.data() + s.size() || !std::isfinite(v)) {
    throw std::runtime_error(where + ": '" + std::string(s) + "' is not a finite number");
  }
  return v;
}

geomag::FieldModel load_models(const std::string& list) {
  std::vector<std::string> paths;
  for (const auto& m : split_commas(list)) paths.push_back(resolve_model(m));
  if (paths.empty()) throw std::runtime_error("--model: no model given");
  return geomag::FieldModel::load(paths);
}

// A time argument: ISO-8601 UTC (contains '-' after the year) or a calendar decimal year.
double parse_time_argument(const std::string& t) {
  if (t.size() >= 8 && t[4] == '-') return time::TaiTime::parse_iso_utc(t).mjd2000_utc();
  return time::mjd2000_from_decimal_year_calendar(parse_number(t, "--time"));
}

struct FieldArgs {
  std::string models, points;
  bool geodetic = false;
  int nmin = 1, nmax = 100000;
  bool extrapolate = false;
};

void run_field(const FieldArgs& a) {
  const geomag::FieldModel model = load_models(a.models);
  std::ifstream in(a.points);
  if (!in) throw std::runtime_error(a.points + ": cannot open points file");
  std::string line, header;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line[0] == '#' || line.find_first_not_of(" \t\r") == std::string::npos) continue;
    header = line;
    break;
  }
  if (header.empty()) throw std::runtime_error(a.points + ": no header line");
  while (!header.empty() && header.back() == '\r') header.pop_back();
  const auto cols = text::split_csv(header, true);
  const std::string height_col = a.geodetic ? "height_km" : "r_km";
  if (cols.size() != 4 || cols[1] != "lat_deg" || cols[2] != "lon_deg" || cols[3] != height_col) {
    throw std::runtime_error(a.points + ":" + std::to_string(lineno) + ": header must be '<time>,lat_deg,lon_deg," +
                             height_col + "' with <time> one of mjd2000, decimal_year, time_utc");
  }
  enum class TimeCol { mjd2000, decimal_year, time_utc } tc;
  if (cols[0] == "mjd2000") {
    tc = TimeCol::mjd2000;
  } else if (cols[0] == "decimal_year") {
    tc = TimeCol::decimal_year;
  } else if (cols[0] == "time_utc") {
    tc = TimeCol::time_utc;
  } else {
    throw std::runtime_error(a.points + ":" + std::to_string(lineno) + ": unknown time column '" +
                             std::string(cols[0]) + "' (mjd2000, decimal_year or time_utc)");
  }

  std::vector<std::string> rows;
  std::vector<geomag::FieldPoint> pts;
  std::vector<double> psi;  // geodetic − geocentric latitude per point
  while (std::getline(in, line)) {
    ++lineno;
    while (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    const std::string where = a.points + ":" + std::to_string(lineno);
    const auto f = text::split_csv(line, true);
    if (f.size() != 4) throw std::runtime_error(where + ": expected 4 fields, found " + std::to_string(f.size()));
    geomag::FieldPoint p;
    try {
      switch (tc) {
        case TimeCol::mjd2000: p.mjd2000 = parse_number(f[0], where); break;
        case TimeCol::decimal_year: p.mjd2000 = time::mjd2000_from_decimal_year_calendar(parse_number(f[0], where)); break;
        case TimeCol::time_utc: p.mjd2000 = time::TaiTime::parse_iso_utc(f[0]).mjd2000_utc(); break;
      }
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(where + ": " + e.what());
    }
    const double lat = parse_number(f[1], where), lon = parse_number(f[2], where), h = parse_number(f[3], where);
    if (std::abs(lat) > 90.0) throw std::runtime_error(where + ": latitude outside [-90, 90]");
    if (a.geodetic) {
      const frames::Geodetic g{lat * kDegToRad, lon * kDegToRad, h * 1000.0};
      const frames::Spherical s = frames::spherical_from_cartesian(frames::cartesian_from_geodetic(g));
      p.r_km = s.r / 1000.0;
      p.theta = s.theta;
      p.phi = s.phi;
      psi.push_back(frames::geodetic_minus_geocentric_latitude(g));
    } else {
      if (!(h > 0.0)) throw std::runtime_error(where + ": radius must be positive");
      p.r_km = h;
      p.theta = (90.0 - lat) * kDegToRad;
      p.phi = lon * kDegToRad;
    }
    pts.push_back(p);
    rows.push_back(line);
  }
  std::vector<geomag::FieldRtp> b(pts.size());
  geomag::EvalOptions o;
  o.nmin = a.nmin;
  o.nmax = a.nmax;
  o.extrapolate = a.extrapolate;
  model.evaluate(pts, b, o);
  std::printf("%s,B_N,B_E,B_C\n", header.c_str());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    frames::Vec3 nec(-b[i].theta, b[i].phi, -b[i].r);
    if (a.geodetic) nec = frames::geodetic_ned_from_geocentric_nec(nec, psi[i]);
    std::printf("%s,%.6f,%.6f,%.6f\n", rows[i].c_str(), nec.x(), nec.y(), nec.z());
  }
}

struct SpectrumArgs {
  std::string models, time;
  double radius_km = geomag::kReferenceRadiusKm;
  bool extrapolate = false;
};

void run_spectrum(const SpectrumArgs& a) {
  const geomag::FieldModel model = load_models(a.models);
  const double t = parse_time_argument(a.time);
  geomag::EvalOptions o;
  o.extrapolate = a.extrapolate;
  const int n = model.nmax(geomag::Source::internal);
  const auto c = model.coefficients(geomag::Source::internal, t, o);
  const auto r = geomag::lowes_mauersberger(c, n, a.radius_km);
  std::printf("n,R_n\n");
  for (int k = 1; k <= n; ++k) std::printf("%d,%.9g\n", k, r[k - 1]);
}

}  // namespace

void register_field(CLI::App& app) {
  auto args = std::make_shared<FieldArgs>();
  CLI::App* sub = app.add_subcommand("field", "Evaluate field models at the points of a CSV file (B in nT)");
  sub->footer("Example: printf 'time_utc,lat_deg,lon_deg,r_km\\n2023-11-20T00:00:00Z,30,120,6821.2\\n' > /tmp/points.csv && build/bin/fgmcal field --model CHAOS-7.18_core.shc,CHAOS-7_static.shc --points /tmp/points.csv");
  sub->add_option("--model", args->models, "Model files (SHC or COF), comma-separated; summed")->required();
  sub->add_option("--points", args->points,
                  "CSV: <mjd2000|decimal_year|time_utc>,lat_deg,lon_deg,r_km (geocentric) or ...,height_km with --geodetic")
      ->required();
  sub->add_flag("--geodetic", args->geodetic, "Positions are WGS84 geodetic; output geodetic north/east/down");
  sub->add_option("--nmin", args->nmin, "Lowest degree")->check(CLI::PositiveNumber);
  sub->add_option("--nmax", args->nmax, "Highest degree")->check(CLI::PositiveNumber);
  sub->add_flag("--extrapolate", args->extrapolate, "Allow times outside the models' validity");
  sub->callback([args] { run_field(*args); });
}

void register_spectrum(CLI::App& app) {
  auto args = std::make_shared<SpectrumArgs>();
  CLI::App* sub = app.add_subcommand("spectrum", "Lowes–Mauersberger spectrum R_n of a model's internal field");
  sub->footer("Example: build/bin/fgmcal spectrum --model CHAOS-7.18_core.shc --time 2023-11-20");
  sub->add_option("--model", args->models, "Model files, comma-separated; their internal parts are summed")->required();
  sub->add_option("--time", args->time, "ISO-8601 UTC time or calendar decimal year")->required();
  sub->add_option("--radius-km", args->radius_km, "Radius [km] (default a = 6371.2)")->check(CLI::PositiveNumber);
  sub->add_flag("--extrapolate", args->extrapolate, "Allow times outside the models' validity");
  sub->callback([args] { run_spectrum(*args); });
}

}  // namespace fgmcal::cli
