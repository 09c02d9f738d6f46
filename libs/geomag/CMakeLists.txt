# fgmcal::geomag — spherical-harmonic field models: readers, synthesis, spectra.
add_library(fgmcal_geomag
  src/coefficients.cpp
  src/time_dependence.cpp
  src/readers.cpp
  src/synthesis.cpp
  src/field_model.cpp
  src/design.cpp
  src/model_files.cpp
)
add_library(fgmcal::geomag ALIAS fgmcal_geomag)
target_include_directories(fgmcal_geomag PUBLIC include)
target_link_libraries(fgmcal_geomag PUBLIC fgmcal::core PRIVATE Eigen3::Eigen fgmcal::warnings)
target_compile_options(fgmcal_geomag PRIVATE $<$<CONFIG:Release>:-O3>)
target_compile_definitions(fgmcal_geomag PRIVATE FGMCAL_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  FGMCAL_INSTALL_DATADIR="${CMAKE_INSTALL_PREFIX}/share/fgmcal")
