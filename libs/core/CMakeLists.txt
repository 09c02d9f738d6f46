# fgmcal::core — time scales, reference frames, rotations (ERFA underneath).
add_library(fgmcal_core
  src/time.cpp
  src/eop.cpp
  src/frames.cpp
  src/rotation.cpp
)
add_library(fgmcal::core ALIAS fgmcal_core)
target_include_directories(fgmcal_core PUBLIC include)
target_link_libraries(fgmcal_core PUBLIC Eigen3::Eigen PRIVATE PkgConfig::ERFA fgmcal::warnings)
