// The daily calibrated FGM product. A day has a product when it has a usable
// scalar calibration and a usable Euler segment covering it; the product is
// (re)written when it is missing or was made from an older calibration
// version (a (scalar day, Euler segment) pair as computed). The store is the
// source of truth: plan() reads what is due, write() makes one day's file
// (written whole under a temporary name, fsync'd, renamed) and records it.
#pragma once

#include <string>
#include <vector>

#include "fgmcal/auxdata/preflight.hpp"
#include "fgmcal/config/config.hpp"
#include "fgmcal/euler/run.hpp"
#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/store/store.hpp"

namespace fgmcal::products {

/// A day whose product is due, with what it is made from.
struct DueDay {
  store::ScalarRecord scalar;
  store::EulerRecord segment;
  long calibration_version = 0;
};

class Writer {
 public:
  /// Reads the pre-flight file and the reference model of the configuration.
  explicit Writer(const config::Config& c);
  /// Days in [from, to) (UTC dates; empty: no bound) whose product is missing or out of date.
  std::vector<DueDay> plan(store::Store& s, const std::string& from = "", const std::string& to = "") const;
  /// Writes the product of one day and records it in the store.
  store::ProductRecord write(store::Store& s, const DueDay& d) const;
  /// The file name of a day's product.
  [[nodiscard]] std::string path(const std::string& date) const;

 private:
  config::Config cfg_;
  auxdata::Preflight pre_;
  geomag::FieldModel model_;
};

}  // namespace fgmcal::products
