// The product files (see files.hpp): ICD §7 CDF, its CSV twin, the calibration product.
#include "fgmcal/products/files.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "fgmcal/cdf/writer.hpp"
#include "fgmcal/core/files.hpp"
#include "fgmcal/core/sha256.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/version.hpp"

namespace fgmcal::products {
using nlohmann::json;

namespace {

std::string fmt(const char* f, double a) {
  char b[64];
  std::snprintf(b, sizeof b, f, a);
  return b;
}

std::string compact(const std::string& date) { return date.substr(0, 4) + date.substr(5, 2) + date.substr(8, 2); }

double day_mjd(const std::string& date) { return time::TaiTime::parse_iso_utc(date).mjd2000_utc(); }

cdf::Value text(const std::string& s) { return cdf::Value::text(s); }

// A zVariable with the ISTP attributes of ICD §7.1.
struct IstpVar {
  const char* name;
  cdf::Type type;
  std::vector<std::int32_t> dims;
  const char* catdesc;
  const char* units;
  const char* var_type;
  double validmin, validmax;
  const char* format;
  const char* depend_0;
};

cdf::Writer::VarId define(cdf::Writer& w, const IstpVar& v, std::int64_t records, const void* data) {
  const auto id = w.variable(v.name, v.type, v.dims, records);
  w.data(id, data);
  std::size_t k = 1;
  for (auto d : v.dims) k *= static_cast<std::size_t>(d);
  w.attribute(id, "FIELDNAM", text(v.name));
  w.attribute(id, "CATDESC", text(v.catdesc));
  w.attribute(id, "UNITS", text(v.units));
  w.attribute(id, "VAR_TYPE", text(v.var_type));
  if (v.depend_0) w.attribute(id, "DEPEND_0", text(v.depend_0));
  switch (v.type) {
    case cdf::Type::uint4:
      w.attribute(id, "FILLVAL", cdf::Value::uint4({kFillUint4}));
      w.attribute(id, "VALIDMIN", cdf::Value::uint4(std::vector<std::uint32_t>(k, static_cast<std::uint32_t>(v.validmin))));
      w.attribute(id, "VALIDMAX", cdf::Value::uint4(std::vector<std::uint32_t>(k, static_cast<std::uint32_t>(v.validmax))));
      break;
    case cdf::Type::int4:
      w.attribute(id, "FILLVAL", cdf::Value::int4({-2147483647 - 1}));
      w.attribute(id, "VALIDMIN", cdf::Value::int4(std::vector<std::int32_t>(k, static_cast<std::int32_t>(v.validmin))));
      w.attribute(id, "VALIDMAX", cdf::Value::int4(std::vector<std::int32_t>(k, static_cast<std::int32_t>(v.validmax))));
      break;
    default:
      w.attribute(id, "FILLVAL", cdf::Value::real(v.type, {kFillDouble}));
      w.attribute(id, "VALIDMIN", cdf::Value::real(v.type, std::vector<double>(k, v.validmin)));
      w.attribute(id, "VALIDMAX", cdf::Value::real(v.type, std::vector<double>(k, v.validmax)));
  }
  w.attribute(id, "FORMAT", text(v.format));
  w.attribute(id, "LABLAXIS", text(v.name));
  return id;
}

std::vector<cdf::Value> texts(const std::vector<std::string>& v) {
  std::vector<cdf::Value> out;
  for (const auto& s : v) out.push_back(text(s));
  return out;
}

void common_globals(cdf::Writer& w, const ProductMeta& m, const std::string& product_type, const std::string& file) {
  w.global("Project", {text("MSS-1 (Macau Science Satellite-1) magnetic field mission")});
  w.global("Mission", {text("MSS-1")});
  w.global("Satellite", {text("A")});
  w.global("Instrument", {text("FGM")});
  w.global("Product_type", {text(product_type)});
  w.global("Logical_file_id", {text(file.substr(0, file.rfind('.')))});
  w.global("Calibration_version", {cdf::Value::int4({static_cast<std::int32_t>(m.calibration_version)})});
  w.global("Software_version", {text(kSoftware)});
  w.global("Generation_date", {text(m.generation_date)});
  w.global("Input_files", texts(input_file_entries(m)));
  w.global("Scalar_parameters", texts(scalar_parameter_entries(m)));
  w.global("Euler_angles_deg", texts(euler_angle_entries(m)));
  w.global("Reference_model", {text(reference_model_text(m))});
  w.global("Selection", texts(selection_entries(m)));
}

std::string base_name(const std::string& path) { return std::filesystem::path(path).filename().string(); }

}  // namespace

std::string product_file_name(const std::string& type, const std::string& date, long version, const std::string& ext) {
  char v[16];
  std::snprintf(v, sizeof v, "%04ld", version);
  const std::string d = compact(date);
  return "MSS1A_" + type + "_" + d + "T000000_" + d + "T235959_" + v + "." + ext;
}

std::vector<std::string> scalar_parameter_entries(const ProductMeta& m) {
  const auto& p = m.scalar.parameters;
  const auto& s = m.scalar.sigma;
  std::vector<std::string> e;
  if (m.scalar.curve) {
    e.push_back("B-spline curve " + m.scalar.curve_id.substr(0, 16) + " (window " + m.scalar.curve_window +
                ", knots " + std::to_string(m.scalar.curve->fit.grid.spacing() / 86400.0).substr(0, 5) +
                " days apart), evaluated at each sample's time; the values below are the curve at 12:00 UTC");
  } else {
    e.push_back("applied day " + m.scalar.date +
                (m.scalar.own_day ? " (the day's own fit)"
                                  : " (nearest usable day; the fit of " + m.date + " is not usable: " + m.scalar_reason + ")"));
  }
  if (!m.scalar.decision.why.empty()) e.push_back("rule: " + m.scalar.decision.why);
  char b[256];
  auto row = [&](const char* f, int k, double v, double sv) {
    std::snprintf(b, sizeof b, f, k + 1, v, sv);
    e.emplace_back(b);
  };
  for (int k = 0; k < 3; ++k) row("b%d = %.5f +- %.5f nT", k, p.offsets_nT[k], s.offsets_nT[k]);
  for (int k = 0; k < 3; ++k) row("S%d = %.9f +- %.9f", k, p.sensitivities[k], s.sensitivities[k]);
  for (int k = 0; k < 3; ++k) row("u%d = %.7f +- %.7f deg", k, p.nonorthogonality_deg[k], s.nonorthogonality_deg[k]);
  std::snprintf(b, sizeof b, "time_shift = %.6f +- %.6f s", p.time_shift_s, s.time_shift_s);
  e.emplace_back(b);
  for (int k = 0; k < 3; ++k) row("scale_per_degC%d = %.4e +- %.4e 1/degC", k, p.scale_per_degC[k], s.scale_per_degC[k]);
  for (int k = 0; k < 3; ++k) row("offset_per_degC%d = %.5f +- %.5f nT/degC", k, p.offset_nT_per_degC[k], s.offset_nT_per_degC[k]);
  for (int k = 0; k < 3; ++k) {
    const auto& h = p.hk_coupling_nT[k];
    std::snprintf(b, sizeof b, "hk_coupling%d = %.5f %.5f %.5f %.5f %.5f nT per (A, A, A m2, A m2, A m2)", k + 1, h[0], h[1], h[2],
                  h[3], h[4]);
    e.emplace_back(b);
  }
  return e;
}

std::vector<std::string> euler_angle_entries(const ProductMeta& m) {
  std::vector<std::string> e;
  if (const auto& c = m.euler_curve; c.curve) {
    e.push_back("B-spline curve " + c.curve_id.substr(0, 16) + " (window " + c.curve_window + ", knots " +
                fmt("%.2f", c.curve->fit.grid.spacing() / 86400.0) +
                " days apart), evaluated at each sample's time; the values below are the curve at the middle of each "
                "segment's part of the day, sigma with the along-track correlation");
  }
  for (const auto& sp : m.euler_rule.spans)
    e.push_back("rule, " + fmt("%.0f", sp.t0 - time::TaiTime::parse_iso_utc(m.date).seconds_since_1958()) + " to " +
                fmt("%.0f", sp.t1 - time::TaiTime::parse_iso_utc(m.date).seconds_since_1958()) + " s of the day: " + sp.decision.why);
  for (const auto& s : m.segments) {
    e.push_back("alpha beta gamma = " + fmt("%.7f", s.euler_deg[0]) + " " + fmt("%.7f", s.euler_deg[1]) + " " +
                fmt("%.7f", s.euler_deg[2]) + " deg; sigma = " + fmt("%.3f", s.sigma_arcsec[0]) + " " +
                fmt("%.3f", s.sigma_arcsec[1]) + " " + fmt("%.3f", s.sigma_arcsec[2]) + " arcsec; segment " + s.start_utc +
                " to " + s.end_utc);
  }
  return e;
}

std::vector<std::string> selection_entries(const ProductMeta& m) {
  const auto& s = m.selection;
  std::vector<std::string> e{"preset " + m.selection_name + " (Flags_Q bit set: criterion NOT met)"};
  if (s.kp_max) e.push_back(std::string("bit 0: Kp ") + (s.kp_strict ? "< " : "<= ") + fmt("%g", *s.kp_max));
  if (s.dst_abs_max_nT) e.push_back(std::string("bit 1: |Dst| ") + (s.dst_inclusive ? "<= " : "< ") + fmt("%g", *s.dst_abs_max_nT) + " nT");
  if (s.ddst_dt_abs_max_nT_per_h) e.push_back("bit 2: |dDst/dt| < " + fmt("%g", *s.ddst_dt_abs_max_nT_per_h) + " nT/h");
  if (s.imf_by_abs_max_nT) e.push_back("bit 3: |IMF By| < " + fmt("%g", *s.imf_by_abs_max_nT) + " nT");
  if (s.mlt_window_h)
    e.push_back("bit 4: magnetic local time (centred dipole) in [" + fmt("%g", (*s.mlt_window_h)[0]) + ", " +
                fmt("%g", (*s.mlt_window_h)[1]) + ") h");
  e.push_back("bit 5: an index needed for the decision is missing");
  return e;
}

std::vector<std::string> input_file_entries(const ProductMeta& m) {
  std::vector<std::string> e;
  for (const auto& f : m.input_files) {
    std::string s = f.at("kind").get<std::string>() + " " + f.at("name").get<std::string>();
    if (f.contains("octets")) s += " (" + std::to_string(f.at("octets").get<std::int64_t>()) + " octets)";
    if (f.contains("sha256")) s += " sha256 " + f.at("sha256").get<std::string>();
    e.push_back(s);
  }
  return e;
}

std::string reference_model_text(const ProductMeta& m) {
  std::string s;
  for (const auto& f : m.model_files) s += (s.empty() ? "" : " + ") + f;
  return s + ", to degree " + std::to_string(m.model_nmax) + " (the Euler angles were estimated against it)";
}

std::string write_product_cdf(const std::string& path, const DayColumns& c, const ProductMeta& m) {
  cdf::Writer w;
  const auto n = static_cast<std::int64_t>(c.n);
  const double e0 = cdf::epoch_from_mjd2000(day_mjd(m.date)), e1 = e0 + 86400000.0;
  const char* T = "Timestamp";
  using cdf::Type;
  define(w, {"Timestamp", Type::epoch, {}, "UTC of the FGM sample", "ms", "support_data", e0, e1, "A24", nullptr}, n, c.epoch.data());
  define(w, {"Latitude", Type::double_, {}, "Geocentric latitude of the spacecraft", "deg", "support_data", -90, 90, "F10.5", T}, n,
         c.latitude_deg.data());
  define(w, {"Longitude", Type::double_, {}, "Geocentric longitude of the spacecraft, -180 to 180", "deg", "support_data", -180,
             180, "F10.5", T},
         n, c.longitude_deg.data());
  define(w, {"Radius", Type::double_, {}, "Geocentric radius of the spacecraft", "m", "support_data", 6.0e6, 8.0e6, "F12.2", T}, n,
         c.radius_m.data());
  define(w, {"F", Type::double_, {}, "CDSM field magnitude interpolated to the FGM sample time", "nT", "data", 0, 80000, "F12.4", T},
         n, c.f_nT.data());
  define(w, {"dF", Type::double_, {}, "F minus the magnitude of B_FGM", "nT", "data", -80000, 80000, "F12.4", T}, n, c.df_nT.data());
  define(w, {"B_FGM", Type::double_, {3}, "Calibrated magnetic field in the orthogonal FGM frame", "nT", "data", -80000, 80000,
             "F12.4", T},
         n, c.b_fgm.data());
  define(w, {"B_NEC", Type::double_, {3}, "Calibrated magnetic field in North, East, Centre (geocentric)", "nT", "data", -80000,
             80000, "F12.4", T},
         n, c.b_nec.data());
  define(w, {"B_error", Type::double_, {3},
             "1 sigma of each B_FGM component: the covariance of the calibration applied, propagated, with the day's noise level",
             "nT", "data", 0, 1000, "F10.4", T},
         n, c.b_error.data());
  define(w, {"q_NEC_CRF", Type::double_, {4}, "Unit quaternion, scalar first, rotating CRF components to NEC components", "-",
             "support_data", -1, 1, "F13.10", T},
         n, c.q_nec_crf.data());
  define(w, {"Att_error", Type::double_, {},
             "1 sigma of the FGM to NEC rotation from the Euler angles applied (the largest of the three, with the along-track "
             "correlation)",
             "mdeg", "data", 0, 1000, "F10.4", T},
         n, c.att_error_mdeg.data());
  define(w, {"Flags_B", Type::uint4, {}, "Flags of the vector (ICD 7.2)", "-", "support_data", 0, 31, "I3", T}, n, c.flags_b.data());
  define(w, {"Flags_F", Type::uint4, {}, "Flags of F (ICD 7.2)", "-", "support_data", 0, 1, "I3", T}, n, c.flags_f.data());
  define(w, {"Flags_Q", Type::uint4, {}, "Quiet-time selection flags, a bit set: criterion not met (ICD 7.2)", "-", "support_data", 0,
             63, "I3", T},
         n, c.flags_q.data());
  common_globals(w, m, "FGM_LR_1B", base_name(path));
  return w.write(path);
}

std::string write_product_csv(const std::string& path, const DayColumns& c, const ProductMeta& m) {
  files::AtomicFile f(path);
  sha256::Hasher h;
  std::string out;
  auto flush = [&](bool force) {
    if (!force && out.size() < (1u << 20)) return;
    f.write(out.data(), out.size());
    h.update(out.data(), out.size());
    out.clear();
  };
  out += "# MSS-1A FGM calibrated data (the columns of ICD 7.1 as text), " + m.date + ", calibration version " +
         std::to_string(m.calibration_version) + ", " + kSoftware + ", generated " + m.generation_date + "\n";
  out += "# Timestamp: UTC (ISO-8601); Latitude, Longitude: geocentric [deg]; Radius [m]; F: CDSM magnitude at the sample [nT]; "
         "dF = F - |B_FGM| [nT]\n";
  out += "# B_FGM: orthogonal FGM frame [nT]; B_NEC: North, East, Centre [nT]; q_NEC_CRF: CRF -> NEC, scalar first; "
         "flags: ICD 7.2; fill value -1.0E31\n";
  out += "# B_error_1..3: 1 sigma of B_FGM's components [nT]; Att_error: 1 sigma of the FGM -> NEC rotation from the Euler "
         "angles [mdeg]\n";
  for (const auto& s : scalar_parameter_entries(m)) out += "# scalar: " + s + "\n";
  for (const auto& s : euler_angle_entries(m)) out += "# euler: " + s + "\n";
  out += "# reference model: " + reference_model_text(m) + "\n";
  out += "Timestamp,Latitude,Longitude,Radius,F,dF,B_FGM_1,B_FGM_2,B_FGM_3,B_N,B_E,B_C,q0,q1,q2,q3,B_error_1,B_error_2,B_error_3,Att_error,Flags_B,Flags_F,Flags_Q\n";
  char line[640];
  auto g = [](double v, const char* f, char* b) {
    if (v == kFillDouble) {
      std::snprintf(b, 24, "-1.0E31");
    } else {
      std::snprintf(b, 24, f, v);
    }
  };
  for (std::size_t i = 0; i < c.n; ++i) {
    char v[23][24];
    const time::TaiTime t = time::TaiTime::from_mjd2000_utc(c.mjd2000[i]);
    g(c.latitude_deg[i], "%.5f", v[0]);
    g(c.longitude_deg[i], "%.5f", v[1]);
    g(c.radius_m[i], "%.2f", v[2]);
    g(c.f_nT[i], "%.4f", v[3]);
    g(c.df_nT[i], "%.4f", v[4]);
    for (int k = 0; k < 3; ++k) g(c.b_fgm[3 * i + k], "%.4f", v[5 + k]);
    for (int k = 0; k < 3; ++k) g(c.b_nec[3 * i + k], "%.4f", v[8 + k]);
    for (int k = 0; k < 4; ++k) g(c.q_nec_crf[4 * i + k], "%.10f", v[11 + k]);
    for (int k = 0; k < 3; ++k) g(c.b_error[3 * i + k], "%.4f", v[15 + k]);
    g(c.att_error_mdeg[i], "%.4f", v[18]);
    std::snprintf(line, sizeof line, "%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%u,%u,%u\n", t.iso_utc(3).c_str(),
                  v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9], v[10], v[11], v[12], v[13], v[14], v[15], v[16],
                  v[17], v[18], c.flags_b[i], c.flags_f[i], c.flags_q[i]);
    out += line;
    flush(false);
  }
  flush(true);
  f.commit();
  return h.hex();
}

json calibration_json(const DayColumns& c, const ProductMeta& m) {
  const auto& p = m.scalar.parameters;
  const auto& s = m.scalar.sigma;
  json j;
  j["format"] = "MSS1A_FGM_CAL_1B/1";
  j["date"] = m.date;
  j["calibration_version"] = m.calibration_version;
  j["software_version"] = kSoftware;
  j["generation_date"] = m.generation_date;
  j["product"] = {{"file", m.product_file}, {"sha256", m.product_sha256}, {"rows", c.n},
                  {"dF_robust_sigma_nT", c.df_robust_sigma_nT}, {"flag_counts", c.counts}};
  j["scalar"] = {{"model", m.scalar.curve ? "spline" : "daily"},
                 {"curve_revision", m.scalar.curve ? json(m.scalar.curve_revision) : json(nullptr)},
                 {"curve_sha256", m.scalar.curve ? json(m.scalar.curve_id) : json(nullptr)},
                 {"curve_window", m.scalar.curve ? json(m.scalar.curve_window) : json(nullptr)},
                 {"applied_day", m.scalar.date},
                 {"own_day", m.scalar.own_day},
                 {"rule", {{"source", source_name(m.scalar.decision.source)}, {"why", m.scalar.decision.why}}},
                 {"reason", m.scalar.own_day ? json(nullptr) : json(m.scalar_reason)},
                 {"offsets_nT", p.offsets_nT},
                 {"offsets_sigma_nT", s.offsets_nT},
                 {"sensitivities", p.sensitivities},
                 {"sensitivities_sigma", s.sensitivities},
                 {"nonorthogonality_deg", p.nonorthogonality_deg},
                 {"nonorthogonality_sigma_deg", s.nonorthogonality_deg},
                 {"time_shift_s", p.time_shift_s},
                 {"time_shift_sigma_s", s.time_shift_s},
                 {"scale_per_degC", p.scale_per_degC},
                 {"scale_per_degC_sigma", s.scale_per_degC},
                 {"offset_nT_per_degC", p.offset_nT_per_degC},
                 {"offset_nT_per_degC_sigma", s.offset_nT_per_degC},
                 {"hk_coupling_nT", p.hk_coupling_nT},
                 {"hk_coupling_sigma_nT", s.hk_coupling_nT}};
  json segs = json::array();
  for (std::size_t k = 0; k < m.segments.size(); ++k) {
    const auto& g = m.segments[k];
    std::size_t rows = 0;
    for (std::size_t i = 0; i < c.n; ++i) rows += c.segment[i] == k ? 1 : 0;
    json e = {{"start_utc", g.start_utc}, {"end_utc", g.end_utc}, {"euler_deg", g.euler_deg},
              {"sigma_arcsec", g.sigma_arcsec}, {"rows_applied", rows}};
    e["residuals"] = k < m.segment_records.size() ? m.segment_records[k].residuals : json::object();
    segs.push_back(e);
  }
  j["euler_segments"] = segs;
  const auto& ec = m.euler_curve;
  j["euler"] = {{"model", ec.curve ? "spline" : "segments"},
                {"curve_revision", ec.curve ? json(ec.curve_revision) : json(nullptr)},
                {"curve_sha256", ec.curve ? json(ec.curve_id) : json(nullptr)},
                {"curve_window", ec.curve ? json(ec.curve_window) : json(nullptr)},
                {"curve_before_revision", ec.curve_before ? json(ec.curve_before_revision) : json(nullptr)}};
  json spans = json::array();
  const double t_day = time::TaiTime::parse_iso_utc(m.date).seconds_since_1958();
  for (const auto& sp : m.euler_rule.spans)
    spans.push_back({{"from_s", sp.t0 - t_day}, {"to_s", sp.t1 - t_day}, {"source", source_name(sp.decision.source)},
                     {"why", sp.decision.why}});
  j["euler"]["rule"] = spans;
  j["selection"] = selection_entries(m);
  j["reference_model"] = reference_model_text(m);
  j["input_files"] = m.input_files;
  return j;
}

std::string write_calibration_json(const std::string& path, const DayColumns& c, const ProductMeta& m) {
  const std::string text = calibration_json(c, m).dump(2) + "\n";
  files::write_atomic(path, text);
  return sha256::of(text);
}

std::string write_calibration_cdf(const std::string& path, const DayColumns& /*c*/, const ProductMeta& m) {
  cdf::Writer w;
  using cdf::Type;
  const auto& p = m.scalar.parameters;
  const auto& s = m.scalar.sigma;
  // One record for the day; one per Euler segment applied.
  const std::vector<double> day{cdf::epoch_from_mjd2000(day_mjd(m.date))};
  std::vector<double> b(p.offsets_nT.begin(), p.offsets_nT.end()), sb(s.offsets_nT.begin(), s.offsets_nT.end());
  std::vector<double> S(p.sensitivities.begin(), p.sensitivities.end()), sS(s.sensitivities.begin(), s.sensitivities.end());
  std::vector<double> u(p.nonorthogonality_deg.begin(), p.nonorthogonality_deg.end()),
      su(s.nonorthogonality_deg.begin(), s.nonorthogonality_deg.end());
  std::vector<double> ts{p.time_shift_s}, sts{s.time_shift_s};
  std::vector<double> kt(p.scale_per_degC.begin(), p.scale_per_degC.end()), skt(s.scale_per_degC.begin(), s.scale_per_degC.end());
  std::vector<double> ot(p.offset_nT_per_degC.begin(), p.offset_nT_per_degC.end()),
      sot(s.offset_nT_per_degC.begin(), s.offset_nT_per_degC.end());
  std::vector<double> hk, shk;
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 5; ++j) {
      hk.push_back(p.hk_coupling_nT[k][j]);
      shk.push_back(s.hk_coupling_nT[k][j]);
    }
  const char* D = "Day";
  define(w, {"Day", Type::epoch, {}, "00:00 UTC of the calibrated day", "ms", "support_data", day[0], day[0], "A24", nullptr}, 1,
         day.data());
  define(w, {"Offsets", Type::double_, {3}, "Scalar calibration: offsets b", "nT", "data", -1e5, 1e5, "F12.5", D}, 1, b.data());
  define(w, {"Offsets_sigma", Type::double_, {3}, "1 sigma of the offsets", "nT", "data", 0, 1e5, "F12.5", D}, 1, sb.data());
  define(w, {"Sensitivities", Type::double_, {3}, "Scalar calibration: sensitivities S", "-", "data", 0, 10, "F13.9", D}, 1, S.data());
  define(w, {"Sensitivities_sigma", Type::double_, {3}, "1 sigma of the sensitivities", "-", "data", 0, 10, "F13.9", D}, 1, sS.data());
  define(w, {"Nonorthogonality", Type::double_, {3}, "Scalar calibration: non-orthogonality angles u", "deg", "data", -90, 90,
             "F12.7", D},
         1, u.data());
  define(w, {"Nonorthogonality_sigma", Type::double_, {3}, "1 sigma of the non-orthogonality angles", "deg", "data", 0, 90, "F12.7", D},
         1, su.data());
  define(w, {"Time_shift", Type::double_, {}, "Scalar calibration: time shift of the FGM (0 if not estimated)", "s", "data", -10, 10,
             "F10.6", D},
         1, ts.data());
  define(w, {"Time_shift_sigma", Type::double_, {}, "1 sigma of the time shift", "s", "data", 0, 10, "F10.6", D}, 1, sts.data());
  define(w, {"Scale_per_degC", Type::double_, {3}, "Sensitivity temperature terms (0 if not estimated)", "1/degC", "data", -1, 1,
             "E12.4", D},
         1, kt.data());
  define(w, {"Scale_per_degC_sigma", Type::double_, {3}, "1 sigma of the sensitivity temperature terms", "1/degC", "data", 0, 1,
             "E12.4", D},
         1, skt.data());
  define(w, {"Offset_per_degC", Type::double_, {3}, "Offset temperature terms (0 if not estimated)", "nT/degC", "data", -1e3, 1e3,
             "F10.5", D},
         1, ot.data());
  define(w, {"Offset_per_degC_sigma", Type::double_, {3}, "1 sigma of the offset temperature terms", "nT/degC", "data", 0, 1e3,
             "F10.5", D},
         1, sot.data());
  define(w, {"HK_coupling", Type::double_, {3, 5}, "Housekeeping coupling per axis (0 if not estimated)", "nT per HK unit", "data",
             -1e5, 1e5, "F10.5", D},
         1, hk.data());
  define(w, {"HK_coupling_sigma", Type::double_, {3, 5}, "1 sigma of the housekeeping coupling", "nT per HK unit", "data", 0, 1e5,
             "F10.5", D},
         1, shk.data());
  std::vector<double> t0, t1, e, se, mm, ms, vm, vs;
  for (std::size_t k = 0; k < m.segments.size(); ++k) {
    const auto& g = m.segments[k];
    t0.push_back(cdf::epoch_from_mjd2000(time::TaiTime::parse_iso_utc(g.start_utc).mjd2000_utc()));
    t1.push_back(cdf::epoch_from_mjd2000(time::TaiTime::parse_iso_utc(g.end_utc).mjd2000_utc()));
    for (int j = 0; j < 3; ++j) {
      e.push_back(g.euler_deg[j]);
      se.push_back(g.sigma_arcsec[j]);
    }
    const json r = k < m.segment_records.size() ? m.segment_records[k].residuals : json::object();
    for (const char* comp : {"N", "E", "C", "F"}) {
      auto val = [&](const char* src, const char* key) {
        if (!r.contains(src) || !r[src].contains(comp) || !r[src][comp].contains(key) || r[src][comp].value("n", 0) == 0)
          return kFillDouble;
        return r[src][comp][key].get<double>();
      };
      mm.push_back(val("model", "mean"));
      ms.push_back(val("model", "std"));
      vm.push_back(val("vfm", "mean"));
      vs.push_back(val("vfm", "std"));
    }
  }
  const auto ns = static_cast<std::int64_t>(m.segments.size());
  const char* G = "Segment_start";
  define(w, {"Segment_start", Type::epoch, {}, "Start of the Euler-angle segment", "ms", "support_data", 0, 4e14, "A24", nullptr}, ns,
         t0.data());
  define(w, {"Segment_end", Type::epoch, {}, "End of the Euler-angle segment (exclusive)", "ms", "support_data", 0, 4e14, "A24", G}, ns,
         t1.data());
  define(w, {"Euler_angles", Type::double_, {3}, "Euler angles alpha, beta, gamma (3-2-3, ASC to FGM)", "deg", "data", -360, 360,
             "F12.7", G},
         ns, e.data());
  define(w, {"Euler_angles_sigma", Type::double_, {3}, "1 sigma of the Euler angles", "arcsec", "data", 0, 1e6, "F10.3", G}, ns,
         se.data());
  define(w, {"Model_residual_mean", Type::double_, {4}, "Mean residual N, E, C, F against the reference model (selected data)", "nT",
             "data", -1e5, 1e5, "F10.4", G},
         ns, mm.data());
  define(w, {"Model_residual_std", Type::double_, {4}, "Standard deviation of the residuals N, E, C, F against the model", "nT",
             "data", 0, 1e5, "F10.4", G},
         ns, ms.data());
  define(w, {"VFM_residual_mean", Type::double_, {4}, "Mean residual N, E, C, F against the VFM", "nT", "data", -1e5, 1e5, "F10.4",
             G},
         ns, vm.data());
  define(w, {"VFM_residual_std", Type::double_, {4}, "Standard deviation of the residuals N, E, C, F against the VFM", "nT", "data",
             0, 1e5, "F10.4", G},
         ns, vs.data());
  common_globals(w, m, "FGM_CAL_1B", base_name(path));
  w.global("Product_file", {text(m.product_file)});
  w.global("Product_sha256", {text(m.product_sha256)});
  return w.write(path);
}

}  // namespace fgmcal::products
