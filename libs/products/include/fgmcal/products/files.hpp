// The files of a day's product: the ICD §7 CDF (or its CSV twin) and the
// calibration product (CDF and JSON), each written whole under a temporary
// name, fsync'd and renamed; every writer returns the SHA-256 of its file.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "fgmcal/products/day.hpp"
#include "fgmcal/store/store.hpp"

namespace fgmcal::products {

/// The processing baseline (ICD §7.3 BB): changes when the algorithms or the layout change what
/// users receive. 02 is the first of ICD issue 3's layout.
inline constexpr int kProcessingBaseline = 2;

/// MSS1A_<type>_YYYYMMDDT000000_YYYYMMDDT235959_BBVV.<extension> (ICD §7): BB the baseline, VV
/// the file version within it (1 to 99; beyond, std::out_of_range: a new baseline is due).
std::string product_file_name(const std::string& type, const std::string& date, int baseline, long file_version,
                              const std::string& extension);

/// What the files say about how the day was made.
struct ProductMeta {
  std::string date;
  long calibration_version = 0;           ///< the store's version of the inputs
  int baseline = kProcessingBaseline;
  long file_version = 1;                   ///< VV
  std::string generation_date;             ///< ISO-8601 UTC
  nlohmann::json input_files;              ///< [{kind, name, …}]
  AppliedScalar scalar;
  std::string scalar_reason;               ///< why the day's own fit is not applied
  std::vector<AppliedSegment> segments;
  std::vector<store::EulerRecord> segment_records;
  AppliedEulerCurve euler_curve;
  AppliedEulerRule euler_rule;
  std::string selection_name;
  euler::Selection selection;
  std::vector<std::string> model_files;
  int model_nmax = 0;
  std::string product_file, product_sha256;  ///< of the main file (for the calibration product)
};

/// Text of the global attributes shared by the files (one string per entry).
std::vector<std::string> scalar_parameter_entries(const ProductMeta& m);
std::vector<std::string> euler_angle_entries(const ProductMeta& m);
std::vector<std::string> selection_entries(const ProductMeta& m);
std::vector<std::string> input_file_entries(const ProductMeta& m);
std::vector<std::string> calibration_model_entries(const ProductMeta& m);
std::string reference_model_text(const ProductMeta& m);

std::string write_product_cdf(const std::string& path, const DayColumns& c, const ProductMeta& m);
/// The CSV twin's column header: ICD §7.1's variables in their order, vectors by component.
inline constexpr const char* kCsvHeader =
    "Timestamp,Latitude,Longitude,Radius,F,F_error,dF,B_FGM_1,B_FGM_2,B_FGM_3,B_N,B_E,B_C,B_error_1,B_error_2,B_error_3,"
    "B_N_Model,B_E_Model,B_C_Model,q1,q2,q3,q4,Att_error,MLT,Flags_B,Flags_F,Flags_Selection";
std::string write_product_csv(const std::string& path, const DayColumns& c, const ProductMeta& m);
std::string write_calibration_cdf(const std::string& path, const DayColumns& c, const ProductMeta& m);
std::string write_calibration_json(const std::string& path, const DayColumns& c, const ProductMeta& m);
/// The calibration product as JSON (what write_calibration_json writes).
nlohmann::json calibration_json(const DayColumns& c, const ProductMeta& m);

}  // namespace fgmcal::products
