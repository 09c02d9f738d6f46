// The reference model of the Euler estimation, from the project's model folder (tests only).
#pragma once

#include <string>

#include "fgmcal/geomag/field_model.hpp"

namespace fgmcal::test {

/// CHAOS-7.18 core + CHAOS-7 static, as config/mss1a.json's euler.models.
inline geomag::FieldModel chaos_reference() {
  const std::string dir = std::string(FGMCAL_SOURCE_DIR) + "/config/models/";
  return geomag::FieldModel::load({dir + "CHAOS-7.18_core.shc", dir + "CHAOS-7_static.shc"});
}

}  // namespace fgmcal::test
