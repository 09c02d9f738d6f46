// A geomagnetic field model as a sum of spherical-harmonic parts
// (e.g. CHAOS core + static, or IGRF alone), evaluated at points given in
// time (MJD2000, UTC days) and geocentric spherical position.
#pragma once

#include <array>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "fgmcal/geomag/model.hpp"
#include "fgmcal/geomag/synthesis.hpp"

namespace fgmcal::geomag {

/// A point of evaluation: time and geocentric spherical position.
struct FieldPoint {
  double mjd2000 = 0.0;  //!< [d] UTC days since 2000-01-01T00:00
  double r_km = 0.0;     //!< [km] geocentric radius
  double theta = 0.0;    //!< [rad] geocentric colatitude
  double phi = 0.0;      //!< [rad] east longitude
};

struct EvalOptions {
  int nmin = 1;              ///< lowest degree included
  int nmax = 100000;         ///< highest degree included
  bool extrapolate = false;  ///< allow times outside a part's validity (linear continuation)
};

class FieldModel {
 public:
  FieldModel() = default;
  explicit FieldModel(std::vector<ShModel> parts);
  /// Loads and sums model files (SHC or COF, told apart by content).
  static FieldModel load(const std::vector<std::string>& paths);

  void add(ShModel part);
  [[nodiscard]] const std::vector<ShModel>& parts() const { return parts_; }
  [[nodiscard]] int nmax(Source source) const;
  [[nodiscard]] std::string describe() const;

  /// Summed coefficients of one source at a time, truncated to [nmin, nmax].
  [[nodiscard]] std::vector<double> coefficients(Source source, double mjd2000, const EvalOptions& o = {}) const;

  /// B at one point, with the coefficients evaluated exactly at its time.
  [[nodiscard]] FieldRtp at(const FieldPoint& p, const EvalOptions& o = {}) const;

  /// B at many points. Designed for along-track series: the coefficients are
  /// evaluated once per stretch of at most 30 min inside one polynomial piece
  /// of every part, and carried to each point's time with their exact local
  /// rate (the neglected ½·c̈·Δt² is below 1e-6 nT for any published model).
  void evaluate(std::span<const FieldPoint> points, std::span<FieldRtp> out, const EvalOptions& o = {}) const;

  /// B along a time-ordered track (`t_s`: each point's time in seconds, any origin): exact
  /// at nodes about `node_spacing_s` apart (the first and last point of every stretch among
  /// them) and, between nodes, the cubic through the four nearest nodes (Lagrange, on the
  /// Earth-fixed Cartesian components, smooth along the track at any latitude). A gap longer
  /// than the spacing starts a new stretch; a stretch of fewer than four nodes, and
  /// node_spacing_s ≤ 0, are evaluated exactly. The interpolation error is that of a cubic:
  /// of order h⁴ · max|∂⁴B/∂t⁴|: at 7.6 km/s and degree 60, 0.002 nT for h = 10 s and
  /// 0.0001 nT for h = 5 s (tests/functional/test_along_track.cpp, against exact synthesis).
  void evaluate_along_track(std::span<const FieldPoint> points, std::span<const double> t_s, std::span<FieldRtp> out,
                            double node_spacing_s, const EvalOptions& o = {}) const;
  /// The same as Earth-fixed Cartesian vectors (x, y, z) [nT]: no conversion between the nodes.
  void evaluate_along_track(std::span<const FieldPoint> points, std::span<const double> t_s,
                            std::span<std::array<double, 3>> xyz, double node_spacing_s, const EvalOptions& o = {}) const;

 private:
  struct Window {
    double from = 0.0, to = 0.0;  // validity in MJD2000
    bool bounded = false;
  };
  void check(std::size_t part, double mjd2000, const EvalOptions& o) const;
  int truncated_nmax(Source s, const EvalOptions& o) const;
  void sum_at(Source s, double mjd2000, const EvalOptions& o, double* values, double* rates) const;

  std::vector<ShModel> parts_;
  std::vector<Window> windows_;
  std::shared_ptr<const Synthesizer> synth_;  // tables up to the highest degree of the parts
};

}  // namespace fgmcal::geomag
