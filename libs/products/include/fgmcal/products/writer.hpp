// The daily products (ICD §7): the calibrated FGM file of a UTC day in CDF
// (MSS1A_FGM_LR_1B_…_VVVV.cdf, or the CSV equivalent), and beside it the
// calibration product of the day (MSS1A_FGM_CAL_1B_…_VVVV.cdf and .json).
//
// A day has a product when its archive holds FGM data, its scalar fit has
// been made (usable or not), an Euler segment overlapping it has been made,
// and some usable scalar day and usable segment exist to apply. The
// calibration version VVVV counts per day (1, 2, …) one per distinct set of
// inputs: the scalar record and segment records applied, the day's archive
// (name and size), the index values over the day, the pre-flight file, the
// field model, the selection and the product layout. The store is the source
// of truth: plan() says what is due, write() makes one day's files (each
// written whole under a temporary name, fsync'd, renamed) and records them
// with their SHA-256 in one transaction, then removes the superseded ones.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "fgmcal/auxdata/indices.hpp"
#include "fgmcal/auxdata/preflight.hpp"
#include "fgmcal/config/config.hpp"
#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/products/day.hpp"
#include "fgmcal/store/store.hpp"

namespace fgmcal::products {

/// Layout version of the product files (part of every calibration version's inputs).
inline constexpr const char* kProductLayout = "MSS1A_FGM_LR_1B/3";

/// A day whose product is due, with what it is made from.
struct DueDay {
  std::string date;
  AppliedScalar scalar;
  std::string scalar_reason;               ///< why the day's own fit is not applied ("" if it is)
  nlohmann::json scalar_record;            ///< the record applied
  std::vector<AppliedSegment> segments;    ///< usable segments that may apply (covering or nearest)
  std::vector<store::EulerRecord> segment_records;
  AppliedEulerCurve euler_curve;           ///< calibration.model = spline, where the rule applies a curve
  AppliedEulerRule euler_rule;             ///< what applies to each part of the day
  nlohmann::json inputs;                   ///< what the calibration version identifies
  std::string fingerprint;                 ///< SHA-256 of `inputs`
  long calibration_version = 0;           ///< the store's version of the day's inputs (1, 2, …)
  long file_version = 0;                  ///< VV: the version's place within the baseline (ICD §7.3)
};

class Writer {
 public:
  /// Reads the pre-flight file, the reference model and the indices of the configuration.
  explicit Writer(const config::Config& c);
  ~Writer();
  Writer(Writer&&) noexcept;
  /// Days in [from, to) (UTC dates; empty: no bound) whose product is missing or out of date.
  /// With `dry`, nothing is written to the store (a new set of inputs is due with version 0):
  /// for watchers asking whether every product is up to date. Between plans the writer keeps
  /// what it read of the history (by revision) and each day's inputs by the identity of what
  /// they are made from, so a plan reads and hashes only what changed.
  /// At most `limit` days are returned (the earliest): a due day holds its records parsed, so a
  /// service that writes as it plans holds a few, not a backlog of them.
  std::vector<DueDay> plan(store::Store& s, const std::string& from = "", const std::string& to = "", bool dry = false,
                           std::size_t limit = SIZE_MAX);
  /// Plans from now on return a due day only once its inputs have been the same for `seconds`
  /// (at the latest 10 × `seconds` after it fell due); 0 (the default): at once. Dry plans do not
  /// wait. The products service sets products.settle_s.
  void set_settle(double seconds) { settle_s_ = seconds; }
  /// Export mode: write() writes the files into the configuration's products folder and returns
  /// their record without storing it or removing any file (an export leaves the pipeline's
  /// records and products alone). Plan an export dry: every day not in that folder is due.
  void set_export(bool on) { export_ = on; }
  /// After a plan that held days back to settle: when the first of them is ready.
  [[nodiscard]] std::optional<std::chrono::steady_clock::time_point> next_settled() const { return next_settled_; }
  /// Writes the product of one day and records it in the store; returns the record. With a
  /// cancel flag, throws Cancelled (nothing written) when it is raised during the work.
  store::ProductRecord write(store::Store& s, const DueDay& d, const std::atomic<bool>* cancel = nullptr);
  /// The path of a day's product of a file version within kProcessingBaseline (ICD §7).
  [[nodiscard]] std::string path(const std::string& date, long file_version) const;
  /// Flag counts of the last day written (rows per flag name).
  [[nodiscard]] const std::map<std::string, std::size_t>& last_counts() const { return last_counts_; }
  /// How the last day's geometry was had (DayColumns::geometry: read or memory).
  [[nodiscard]] const std::string& last_geometry() const { return last_geometry_; }

 private:
  std::string file_sha256(const std::string& path);
  nlohmann::json input_files();  ///< index files, pre-flight file, models (the archive is per day)
  config::Config cfg_;
  auxdata::Preflight pre_;
  geomag::FieldModel model_;
  std::vector<std::string> model_files_;
  std::string model_id_;  ///< SHA-256 of the model files (the geometry cache's key)
  auxdata::GeomagneticIndices idx_;
  std::string index_signature_;
  std::map<std::string, std::pair<std::string, std::string>> hash_cache_;  // path → (size:mtime, sha256)
  std::map<std::string, std::size_t> last_counts_;
  std::string last_geometry_;
  double settle_s_ = 0.0;
  bool export_ = false;
  std::optional<std::chrono::steady_clock::time_point> next_settled_;
  struct Memo;  ///< what plans know of the history between them (writer.cpp)
  std::unique_ptr<Memo> memo_;
};

}  // namespace fgmcal::products
