// A day's geometry, computed once: for every FGM sample, the position, the
// star-tracker attitude, CRF → ITRF and the reference model field at the
// time of validity (tag + the scalar calibration's time
// shift δ). The Euler estimation and the day's product read the same rows,
// so that both see one geometry and neither computes it twice.
//
// Rows come in chunks of kGeometryChunkRows, computed when first asked for
// (each chunk from the dataset alone: its result does not depend on which
// rows were asked before). The Euler service writes the cache file
// (`<archive>/geometry/MSS1A_GEO_<date>.bin`) as it computes the chunks;
// commit() writes the chunks nobody asked for, then the header, and renames
// the file into place, so a reader sees a whole file or none. The products
// service opens it and reads the rows; on a miss it computes them itself.
// A reader holds the file open: a file replaced meanwhile does not change
// the rows it reads.
//
// The key is the file's header and names everything the rows depend on: the
// layout version, the day's FGM samples (count, first and last time), the
// archive file they were read from (its octets, and its modification time
// taken before the read: the archive is append-only, so these name its
// content), δ (bit for bit), the model files' SHA-256, the model degree, the
// node spacing of the along-track model and the Earth-orientation parameters
// in use (none: zero polar motion and UT1 − UTC, ICD §1). Any change of
// these makes the file a miss, computed again and replaced. The cache is
// derived data: deleting it loses nothing.
//
// Gaps: an attitude or position between two samples is stored with the
// interval it was interpolated across (0 at a sample's own tag), so each
// reader applies its own limit (the Euler estimation 1.5 cadences, the
// product ICD §7.2's 10 s) to the same rows. A position is also stored with
// the distance to the nearest GPS sample, which ICD §7.2's bit 5 looks at:
// across an interval up to 2 kPositionReachS it is cubic Hermite between the
// two samples; in a longer gap (or beyond the series' ends) the orbit is
// propagated from the nearest sample, when that lies within kPositionReachS
// (Earth-fixed frame: two-body and J2 gravity with the Coriolis and
// centrifugal terms, RK4 in steps of at most 10 s).
#pragma once

#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "fgmcal/core/frames.hpp"
#include "fgmcal/dataset/dataset.hpp"
#include "fgmcal/geomag/field_model.hpp"

namespace fgmcal::euler {

inline constexpr int kGeometryLayout = 2;
inline constexpr std::size_t kGeometryChunkRows = 4096;
/// Attitude and position neighbours are looked for this far before a chunk's first row [s]
/// (beyond any reader's gap limit, so a chunk's rows equal those of a whole-day pass).
inline constexpr double kGeometryLookbackS = 600.0;
/// A position is given where a GPS sample lies within this [s] (ICD §7.2 bit 5).
inline constexpr double kPositionReachS = 60.0;

/// One FGM sample's geometry at its time of validity (136 octets).
struct GeometryRow {
  double r_itrf_m[3];        ///< NaN: no position (no GPS sample at or before and after)
  double position_gap_s;     ///< 0: at a GPS tag; else the interval interpolated across (∞: propagated)
  double position_reach_s;   ///< the distance to the nearest GPS sample (0 at its tag)
  double q_crf_asc[4];       ///< CRF → ASC, scalar first; NaN: no attitude
  double attitude_gap_s;     ///< 0: at an ASC tag; else the interval interpolated across
  double q_crf_itrf[4];      ///< CRF → ITRF (IAU 2006/2000A) as a unit quaternion, scalar first, q0 ≥ 0
  double b_model_itrf[3];    ///< reference model field [nT], Earth-fixed; NaN without position

  [[nodiscard]] bool has_position() const { return r_itrf_m[0] == r_itrf_m[0]; }
  [[nodiscard]] bool has_attitude() const { return q_crf_asc[0] == q_crf_asc[0]; }
};

/// Rows one after another for one thread: position, attitude and CRF → ITRF (no model
/// field), for any δ per row. Rows must be asked for in increasing time.
class RowComputer {
 public:
  RowComputer(const dataset::Dataset& d, double t_first);
  void compute(std::size_t fgm_index, double time_shift_s, GeometryRow& out);

 private:
  const dataset::Dataset& d_;
  std::size_t ia_, ig_;
  frames::CrfToItrf c2t_;
};

class DayGeometry {
 public:
  struct Spec {
    const dataset::Dataset* data = nullptr;
    std::size_t i0 = 0, i1 = 0;       ///< FGM samples [i0, i1)
    double t_from = 0.0, t_to = 0.0;  ///< the period they lie in (TAI s since 1958; for MJD2000)
    double time_shift_s = 0.0;        ///< δ
    const geomag::FieldModel* model = nullptr;  ///< null: no model field (NaN)
    int model_nmax = 60;
    double node_spacing_s = 10.0;     ///< the model exactly at nodes this far apart, cubic between (0: every row)
    std::string model_id;             ///< SHA-256 of the model files (the key)
    std::string file;                 ///< the cache file; empty: rows in memory only
    /// Read the cache file only: on a miss, rows in memory without the model field (a reader
    /// that does not need it, and must not fail where the model does not reach).
    bool read_only = false;
    /// Rows computed one at a time as asked for, without the model field (no file, no chunks):
    /// for a reader that takes a few rows of many (e.g. every 30th) and synthesises the model
    /// at those it keeps, together.
    bool sparse = false;
  };

  explicit DayGeometry(Spec s);
  ~DayGeometry();
  DayGeometry(const DayGeometry&) = delete;
  DayGeometry& operator=(const DayGeometry&) = delete;

  /// True when the rows come from a cache file whose key matched.
  [[nodiscard]] bool cached() const { return cached_; }
  [[nodiscard]] const std::string& key() const { return key_; }
  [[nodiscard]] const Spec& spec() const { return s_; }

  /// Sequential access for one thread (several cursors may run at once).
  class Cursor {
   public:
    explicit Cursor(DayGeometry& g) : g_(&g) {}
    /// The row of FGM sample i (i0 ≤ i < i1).
    const GeometryRow& row(std::size_t i);

   private:
    DayGeometry* g_;
    std::size_t chunk_ = SIZE_MAX;
    std::vector<GeometryRow> rows_;
    std::optional<RowComputer> one_by_one_;  // Spec::sparse
  };
  Cursor cursor() { return Cursor(*this); }

  /// With a file being written: computes the chunks not yet asked for, writes the header and
  /// renames the file into place. Returns why the file could not be written (empty: written,
  /// or nothing to write); never throws for that: the rows stand, the next reader recomputes.
  std::string commit();

 private:
  void chunk(std::size_t k, std::vector<GeometryRow>& out);
  void compute_chunk(std::size_t k, std::vector<GeometryRow>& out) const;

  Spec s_;
  std::string key_;
  std::size_t n_chunks_ = 0;
  std::uint64_t header_octets_ = 0;
  int fd_ = -1;
  bool cached_ = false;
  std::string tmp_;
  std::mutex mutex_;            // guards written_ and the file's state
  std::vector<bool> written_;   // chunks written to the temporary file
  bool write_failed_ = false;
};

/// Retention of the cache folder: removes the day files (`MSS1A_GEO_<date>.bin`) of dates before
/// `oldest_kept` (YYYY-MM-DD), and temporary files a process left (a kill during a write) that
/// are older than an hour. Returns the files removed; what cannot be removed is left, unnamed.
std::size_t prune_geometry_files(const std::string& folder, const std::string& oldest_kept);

/// SHA-256 over the contents of the model files, in order (the cache key's model identity).
std::string model_files_id(const std::vector<std::string>& paths);

}  // namespace fgmcal::euler
