// The product files (see files.hpp): ICD §7 CDF, its CSV twin, the calibration product.
#include "fgmcal/products/files.hpp"

#include <algorithm>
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
  const char* label_ptr = nullptr;  ///< LABL_PTR_1 of a vector (its label variable)
  std::string var_notes = {};       ///< VAR_NOTES (the flags' bit meanings)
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
  w.attribute(id, "DISPLAY_TYPE", text("time_series"));
  w.attribute(id, "SCALETYP", text("linear"));
  if (v.label_ptr) {
    w.attribute(id, "LABL_PTR_1", text(v.label_ptr));
  } else {
    w.attribute(id, "LABLAXIS", text(v.name));
  }
  if (!v.var_notes.empty()) w.attribute(id, "VAR_NOTES", text(v.var_notes));
  return id;
}

// An ISTP label variable (VAR_TYPE metadata, CDF_CHAR, no record variance) naming a vector's components.
void label(cdf::Writer& w, const char* name, const char* of, const std::vector<std::string>& components) {
  const auto id = w.text_variable(name, components);
  w.attribute(id, "FIELDNAM", text(name));
  w.attribute(id, "CATDESC", text(std::string("Component labels of ") + of));
  w.attribute(id, "VAR_TYPE", text("metadata"));
  std::string format = "A";
  format.append(std::to_string(components.front().size()));
  w.attribute(id, "FORMAT", text(format));
}

// A term of the scalar calibration is estimated when it has a σ (a term not estimated has none).
bool estimated(double sigma) { return sigma > 0.0; }
template <std::size_t N>
bool estimated(const std::array<double, N>& sigma) {
  return std::any_of(sigma.begin(), sigma.end(), [](double x) { return x > 0.0; });
}

const char* kFlagsBNotes =
    "bit 0 (1): no attitude: the sample lies in a gap of the star-tracker data longer than 10 s (or beyond its ends): "
    "B_NEC, q_NEC_CRF and Att_error are FILLVAL\n"
    "bit 1 (2): attitude interpolated across a gap longer than 1 s and at most 10 s\n"
    "bit 2 (4): the scalar calibration applied is not supported by the day's own data (daily model: the nearest usable "
    "day's parameters; curve model: the curve there is constrained by other days only)\n"
    "bit 3 (8): the Euler angles applied are not supported by data of their own: no usable segment covers the sample "
    "(daily model: the nearest usable segment's angles; curve model: constrained by other segments only, or held at its "
    "last value)\n"
    "bit 4 (16): |dF| exceeds 5 robust standard deviations of the day's dF\n"
    "bit 5 (32): no position: no GPS sample within 60 s: Latitude, Longitude, Radius, B_NEC, B_NEC_Model and MLT are FILLVAL";
const char* kFlagsFNotes = "bit 0 (1): no CDSM sample within +-1 s: F, F_error and dF are FILLVAL";
const char* kFlagsSelectionNotes =
    "a bit set means the criterion is NOT met (thresholds: global attribute Selection)\n"
    "bit 0 (1): Kp\nbit 1 (2): |Dst|\nbit 2 (4): |dDst/dt|\nbit 3 (8): |IMF By|\n"
    "bit 4 (16): magnetic local time outside the night window\n"
    "bit 5 (32): an index needed for the decision is missing";

std::string two_digits(long v) {
  char b[24];
  std::snprintf(b, sizeof b, "%02ld", v);
  return b;
}

std::vector<cdf::Value> texts(const std::vector<std::string>& v) {
  std::vector<cdf::Value> out;
  for (const auto& s : v) out.push_back(text(s));
  return out;
}

// ICD §7.3: ISTP's global attributes, then the mission's.
void common_globals(cdf::Writer& w, const ProductMeta& m, const std::string& product_type, const std::string& file) {
  const std::string bbvv = two_digits(m.baseline) + two_digits(m.file_version);
  const bool cal = product_type == "FGM_CAL_1B";
  w.global("Project", {text("MSS-1")});
  w.global("Source_name", {text("MSS1A>Macau Science Satellite-1A")});
  w.global("Discipline", {text("Space Physics>Magnetospheric Science")});
  w.global("Data_type", {text("LR_1B>Low rate level 1b")});
  w.global("Descriptor", {text("FGM>Fluxgate Magnetometer")});
  w.global("Data_version", {text(bbvv)});
  w.global("Logical_file_id", {text(file.substr(0, file.rfind('.')))});
  w.global("Logical_source", {text(cal ? "MSS1A_FGM_CAL_1B" : "MSS1A_FGM_LR_1B")});
  w.global("Logical_source_description",
           {text(cal ? "MSS-1A fluxgate magnetometer: the day's calibration parameters, Euler angles and residual statistics"
                     : "MSS-1A fluxgate magnetometer: calibrated magnetic field at the FGM rate, level 1b")});
  w.global("PI_name", {text("MSS-1 magnetometer team")});
  w.global("PI_affiliation", {text("State Key Laboratory of Lunar and Planetary Sciences, Macau University of Science and Technology")});
  w.global("TEXT", {text(cal ? "The calibration the day's MSS1A_FGM_LR_1B file applies: scalar parameters (F = S P B + b) with "
                               "their sigma, Euler angles (3-2-3, ASC to FGM) with sigma, residuals against the reference "
                               "model and the VFM. Layout: fgmcal ICD section 7.4; documentation: docs/products.md."
                             : "Calibrated fluxgate magnetometer data of MSS-1A, one record per FGM sample, laid out after "
                               "Swarm's MAGx_LR_1B: B_FGM in the orthogonal FGM frame, B_NEC in North-East-Centre, "
                               "q_NEC_CRF scalar-last as in Swarm, per-sample errors, flags. Layout: fgmcal ICD section 7; "
                               "documentation: docs/products.md.")});
  w.global("Instrument_type", {text("Magnetic Fields (space)")});
  w.global("Mission_group", {text("MSS")});
  w.global("Generated_by", {text(kSoftware)});
  w.global("Generation_date", {text(m.generation_date)});
  w.global("Acknowledgement", {text("Data of the Macau Science Satellite-1 mission (MSS-1A). Please acknowledge the MSS-1 "
                                    "mission in publications using these data.")});
  w.global("Rules_of_use", {text("Free use for scientific purposes with acknowledgement of the MSS-1 mission; the daily file "
                                 "of the highest baseline and file version is the product of record.")});
  w.global("Mission", {text("MSS-1")});
  w.global("Satellite", {text("A")});
  w.global("Instrument", {text("FGM")});
  w.global("Product_type", {text(product_type)});
  w.global("Processing_baseline", {text(two_digits(m.baseline))});
  w.global("File_version", {text(two_digits(m.file_version))});
  w.global("Software_version", {text(kSoftware)});
  w.global("Input_files", texts(input_file_entries(m)));
  w.global("Calibration_model", texts(calibration_model_entries(m)));
  w.global("Scalar_parameters", texts(scalar_parameter_entries(m)));
  w.global("Euler_angles_deg", texts(euler_angle_entries(m)));
  w.global("Reference_model", {text(reference_model_text(m))});
  w.global("Selection", texts(selection_entries(m)));
}

std::string base_name(const std::string& path) { return std::filesystem::path(path).filename().string(); }

}  // namespace

std::string product_file_name(const std::string& type, const std::string& date, int baseline, long file_version,
                              const std::string& ext) {
  if (baseline < 1 || baseline > 99) throw std::out_of_range("processing baseline " + std::to_string(baseline) + ": 01 to 99");
  if (file_version < 1 || file_version > 99)
    throw std::out_of_range("file version " + std::to_string(file_version) + " of " + date + " in baseline " +
                            two_digits(baseline) + ": ICD 7.3 gives it two digits (01 to 99); a new processing baseline is due");
  const std::string d = compact(date);
  return "MSS1A_" + type + "_" + d + "T000000_" + d + "T235959_" + two_digits(baseline) + two_digits(file_version) + "." + ext;
}

std::vector<std::string> calibration_model_entries(const ProductMeta& m) {
  std::vector<std::string> e;
  if (m.scalar.curve) {
    e.push_back("scalar: curve " + m.scalar.curve_id.substr(0, 16) + " (window " + m.scalar.curve_window + ", knots " +
                fmt("%.2f", m.scalar.curve->fit.grid.spacing() / 86400.0) + " days apart)");
  } else {
    e.push_back("scalar: daily, the fit of " + m.scalar.date + (m.scalar.own_day ? " (the day's own)" : " (the nearest usable day)"));
  }
  if (!m.scalar.decision.why.empty()) e.push_back("scalar rule: " + m.scalar.decision.why);
  const auto& c = m.euler_curve;
  if (c.curve) {
    e.push_back("euler: curve " + c.curve_id.substr(0, 16) + " (window " + c.curve_window + ", knots " +
                fmt("%.2f", c.curve->fit.grid.spacing() / 86400.0) + " days apart)");
  } else {
    e.push_back("euler: daily, the segments listed in Euler_angles_deg");
  }
  return e;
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
  // The optional terms, only those estimated (ICD §7.3).
  if (estimated(s.time_shift_s)) {
    std::snprintf(b, sizeof b, "time_shift = %.6f +- %.6f s", p.time_shift_s, s.time_shift_s);
    e.emplace_back(b);
  }
  if (estimated(s.scale_per_degC))
    for (int k = 0; k < 3; ++k) row("scale_per_degC%d = %.4e +- %.4e 1/degC", k, p.scale_per_degC[k], s.scale_per_degC[k]);
  if (estimated(s.offset_nT_per_degC))
    for (int k = 0; k < 3; ++k) row("offset_per_degC%d = %.5f +- %.5f nT/degC", k, p.offset_nT_per_degC[k], s.offset_nT_per_degC[k]);
  for (int k = 0; k < 3; ++k) {
    if (!estimated(s.hk_coupling_nT[k])) continue;
    const auto& h = p.hk_coupling_nT[k];
    const auto& sh = s.hk_coupling_nT[k];
    std::snprintf(b, sizeof b,
                  "hk_coupling%d = %.5f %.5f %.5f %.5f %.5f +- %.5f %.5f %.5f %.5f %.5f nT per (A, A, A m2, A m2, A m2)", k + 1,
                  h[0], h[1], h[2], h[3], h[4], sh[0], sh[1], sh[2], sh[3], sh[4]);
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
  std::vector<std::string> e{"preset " + m.selection_name + " (Flags_Selection bit set: criterion NOT met)"};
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
  // ICD §7.1, in its order; then the label variables.
  define(w, {"Timestamp", Type::epoch, {}, "UTC of the FGM sample", "ms", "support_data", e0, e1, "A24", nullptr}, n, c.epoch.data());
  define(w, {"Latitude", Type::double_, {}, "Geocentric latitude of the spacecraft (ITRF)", "deg", "support_data", -90, 90, "F10.5", T},
         n, c.latitude_deg.data());
  define(w, {"Longitude", Type::double_, {}, "Geocentric longitude of the spacecraft (ITRF), -180 to 180", "deg", "support_data",
             -180, 180, "F10.5", T},
         n, c.longitude_deg.data());
  define(w, {"Radius", Type::double_, {}, "Geocentric radius of the spacecraft (ITRF)", "m", "support_data", 6.0e6, 8.0e6, "F12.2", T},
         n, c.radius_m.data());
  define(w, {"F", Type::double_, {}, "CDSM field magnitude at the sample time (interpolated as the scalar calibration does)", "nT",
             "data", 0, 80000, "F12.4", T},
         n, c.f_nT.data());
  define(w, {"F_error", Type::double_, {}, "1 sigma of F: the CDSM noise level and the interpolation", "nT", "data", 0, 1000,
             "F10.4", T},
         n, c.f_error_nT.data());
  define(w, {"dF", Type::double_, {}, "F minus the magnitude of B_FGM: the scalar residual of the calibration", "nT", "data", -80000,
             80000, "F12.4", T},
         n, c.df_nT.data());
  define(w, {"B_FGM", Type::double_, {3}, "Calibrated magnetic field in the orthogonal FGM frame", "nT", "data", -80000, 80000,
             "F12.4", T, "B_FGM_label"},
         n, c.b_fgm.data());
  define(w, {"B_NEC", Type::double_, {3}, "Calibrated magnetic field in North, East, Centre (geocentric)", "nT", "data", -80000,
             80000, "F12.4", T, "B_NEC_label"},
         n, c.b_nec.data());
  define(w, {"B_error", Type::double_, {3},
             "1 sigma of each B_FGM component: the covariance of the calibration applied, propagated, with the day's noise level",
             "nT", "data", 0, 1000, "F10.4", T, "B_error_label"},
         n, c.b_error.data());
  define(w, {"B_NEC_Model", Type::double_, {3}, "The reference model (global attribute Reference_model) at the sample, in NEC",
             "nT", "support_data", -80000, 80000, "F12.4", T, "B_NEC_Model_label"},
         n, c.b_nec_model.data());
  define(w, {"q_NEC_CRF", Type::double_, {4},
             "Unit quaternion rotating CRF components to NEC components, Swarm's order (q1, q2, q3, q4), q4 the scalar part",
             "-", "support_data", -1, 1, "F13.10", T, "q_NEC_CRF_label"},
         n, c.q_nec_crf.data());
  define(w, {"Att_error", Type::double_, {},
             "1 sigma of the FGM to NEC rotation from the Euler angles applied (the largest of the three, with the along-track "
             "correlation)",
             "mdeg", "data", 0, 1000, "F10.4", T},
         n, c.att_error_mdeg.data());
  define(w, {"MLT", Type::double_, {}, "Magnetic local time (centred dipole of the reference model) of the selection", "h",
             "support_data", 0, 24, "F8.4", T},
         n, c.mlt_h.data());
  define(w, {"Flags_B", Type::uint4, {}, "Flags of the vector (ICD 7.2)", "-", "support_data", 0, 63, "I3", T, nullptr, kFlagsBNotes},
         n, c.flags_b.data());
  define(w, {"Flags_F", Type::uint4, {}, "Flags of F (ICD 7.2)", "-", "support_data", 0, 1, "I3", T, nullptr, kFlagsFNotes}, n,
         c.flags_f.data());
  define(w, {"Flags_Selection", Type::uint4, {}, "Quiet-time selection flags, a bit set: criterion not met (ICD 7.2)", "-",
             "support_data", 0, 63, "I3", T, nullptr, kFlagsSelectionNotes},
         n, c.flags_selection.data());
  label(w, "B_FGM_label", "B_FGM", {"B_1", "B_2", "B_3"});
  label(w, "B_NEC_label", "B_NEC", {"B_N", "B_E", "B_C"});
  label(w, "B_NEC_Model_label", "B_NEC_Model", {"B_N", "B_E", "B_C"});
  label(w, "B_error_label", "B_error", {"dB_1", "dB_2", "dB_3"});
  label(w, "q_NEC_CRF_label", "q_NEC_CRF", {"q1", "q2", "q3", "q4"});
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
  out += "# MSS-1A FGM calibrated data (the columns of ICD 7.1 as text), " + m.date + ", baseline " + two_digits(m.baseline) +
         ", file version " + two_digits(m.file_version) + ", " + kSoftware + ", generated " + m.generation_date + "\n";
  out += "# Timestamp: UTC (ISO-8601); Latitude, Longitude: geocentric [deg]; Radius [m]; F: CDSM magnitude at the sample [nT], "
         "F_error its 1 sigma [nT]; dF = F - |B_FGM| [nT]\n";
  out += "# B_FGM: orthogonal FGM frame [nT]; B_NEC: North, East, Centre [nT]; B_N_Model..B_C_Model: the reference model in NEC "
         "[nT]; q1..q4: q_NEC_CRF, CRF -> NEC, q4 the scalar part (Swarm's order); flags: ICD 7.2; fill value -1.0E31\n";
  out += "# B_error_1..3: 1 sigma of B_FGM's components [nT]; Att_error: 1 sigma of the FGM -> NEC rotation from the Euler "
         "angles [mdeg]; MLT: magnetic local time [h]\n";
  for (const auto& s : scalar_parameter_entries(m)) out += "# scalar: " + s + "\n";
  for (const auto& s : euler_angle_entries(m)) out += "# euler: " + s + "\n";
  out += "# reference model: " + reference_model_text(m) + "\n";
  out += kCsvHeader;
  out += "\n";
  char line[896];
  auto g = [](double v, const char* f, char* b) {
    if (v == kFillDouble) {
      std::snprintf(b, 24, "-1.0E31");
    } else {
      std::snprintf(b, 24, f, v);
    }
  };
  for (std::size_t i = 0; i < c.n; ++i) {
    char v[25][24];
    const time::TaiTime t = time::TaiTime::from_mjd2000_utc(c.mjd2000[i]);
    g(c.latitude_deg[i], "%.5f", v[0]);
    g(c.longitude_deg[i], "%.5f", v[1]);
    g(c.radius_m[i], "%.2f", v[2]);
    g(c.f_nT[i], "%.4f", v[3]);
    g(c.f_error_nT[i], "%.4f", v[4]);
    g(c.df_nT[i], "%.4f", v[5]);
    for (int k = 0; k < 3; ++k) g(c.b_fgm[3 * i + k], "%.4f", v[6 + k]);
    for (int k = 0; k < 3; ++k) g(c.b_nec[3 * i + k], "%.4f", v[9 + k]);
    for (int k = 0; k < 3; ++k) g(c.b_error[3 * i + k], "%.4f", v[12 + k]);
    for (int k = 0; k < 3; ++k) g(c.b_nec_model[3 * i + k], "%.4f", v[15 + k]);
    for (int k = 0; k < 4; ++k) g(c.q_nec_crf[4 * i + k], "%.10f", v[18 + k]);
    g(c.att_error_mdeg[i], "%.4f", v[22]);
    g(c.mlt_h[i], "%.4f", v[23]);
    int at = std::snprintf(line, sizeof line, "%s", t.iso_utc(3).c_str());
    for (int k = 0; k < 24; ++k) at += std::snprintf(line + at, sizeof line - static_cast<std::size_t>(at), ",%s", v[k]);
    std::snprintf(line + at, sizeof line - static_cast<std::size_t>(at), ",%u,%u,%u\n", c.flags_b[i], c.flags_f[i],
                  c.flags_selection[i]);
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
  j["format"] = "MSS1A_FGM_CAL_1B/2";
  j["date"] = m.date;
  j["processing_baseline"] = two_digits(m.baseline);
  j["file_version"] = two_digits(m.file_version);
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
                 // The optional terms: null when not estimated (ICD §7.4: never 0 +- 0).
                 {"time_shift_s", estimated(s.time_shift_s) ? json(p.time_shift_s) : json(nullptr)},
                 {"time_shift_sigma_s", estimated(s.time_shift_s) ? json(s.time_shift_s) : json(nullptr)},
                 {"scale_per_degC", estimated(s.scale_per_degC) ? json(p.scale_per_degC) : json(nullptr)},
                 {"scale_per_degC_sigma", estimated(s.scale_per_degC) ? json(s.scale_per_degC) : json(nullptr)},
                 {"offset_nT_per_degC", estimated(s.offset_nT_per_degC) ? json(p.offset_nT_per_degC) : json(nullptr)},
                 {"offset_nT_per_degC_sigma", estimated(s.offset_nT_per_degC) ? json(s.offset_nT_per_degC) : json(nullptr)}};
  json hk = json::array(), shk = json::array();
  bool any_hk = false;
  for (int k = 0; k < 3; ++k) {
    const bool e = estimated(s.hk_coupling_nT[k]);
    any_hk = any_hk || e;
    hk.push_back(e ? json(p.hk_coupling_nT[k]) : json(nullptr));
    shk.push_back(e ? json(s.hk_coupling_nT[k]) : json(nullptr));
  }
  j["scalar"]["hk_coupling_nT"] = any_hk ? hk : json(nullptr);
  j["scalar"]["hk_coupling_sigma_nT"] = any_hk ? shk : json(nullptr);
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
  // The optional terms: FILLVAL when not estimated (ICD §7.4: never 0 +- 0).
  auto or_fill = [](bool est, double v) { return est ? v : kFillDouble; };
  const bool e_ts = estimated(s.time_shift_s), e_kt = estimated(s.scale_per_degC), e_ot = estimated(s.offset_nT_per_degC);
  std::vector<double> ts{or_fill(e_ts, p.time_shift_s)}, sts{or_fill(e_ts, s.time_shift_s)}, kt, skt, ot, sot;
  for (int k = 0; k < 3; ++k) {
    kt.push_back(or_fill(e_kt, p.scale_per_degC[k]));
    skt.push_back(or_fill(e_kt, s.scale_per_degC[k]));
    ot.push_back(or_fill(e_ot, p.offset_nT_per_degC[k]));
    sot.push_back(or_fill(e_ot, s.offset_nT_per_degC[k]));
  }
  std::vector<double> hk, shk;
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 5; ++j) {
      const bool e = estimated(s.hk_coupling_nT[k]);
      hk.push_back(or_fill(e, p.hk_coupling_nT[k][j]));
      shk.push_back(or_fill(e, s.hk_coupling_nT[k][j]));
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
  define(w, {"Time_shift", Type::double_, {}, "Scalar calibration: time shift of the FGM (FILLVAL if not estimated)", "s", "data", -10, 10,
             "F10.6", D},
         1, ts.data());
  define(w, {"Time_shift_sigma", Type::double_, {}, "1 sigma of the time shift", "s", "data", 0, 10, "F10.6", D}, 1, sts.data());
  define(w, {"Scale_per_degC", Type::double_, {3}, "Sensitivity temperature terms (FILLVAL if not estimated)", "1/degC", "data", -1, 1,
             "E12.4", D},
         1, kt.data());
  define(w, {"Scale_per_degC_sigma", Type::double_, {3}, "1 sigma of the sensitivity temperature terms", "1/degC", "data", 0, 1,
             "E12.4", D},
         1, skt.data());
  define(w, {"Offset_per_degC", Type::double_, {3}, "Offset temperature terms (FILLVAL if not estimated)", "nT/degC", "data", -1e3, 1e3,
             "F10.5", D},
         1, ot.data());
  define(w, {"Offset_per_degC_sigma", Type::double_, {3}, "1 sigma of the offset temperature terms", "nT/degC", "data", 0, 1e3,
             "F10.5", D},
         1, sot.data());
  define(w, {"HK_coupling", Type::double_, {3, 5}, "Housekeeping coupling per axis (FILLVAL if not estimated)", "nT per HK unit", "data",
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
