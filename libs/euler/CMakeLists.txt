# fgmcal::euler — Euler angles against a reference model: geometry, selection, estimator, validation, periodogram.
add_library(fgmcal_euler src/geometry.cpp src/day_geometry.cpp src/selection.cpp src/estimator.cpp src/run.cpp)
add_library(fgmcal::euler ALIAS fgmcal_euler)
target_include_directories(fgmcal_euler PUBLIC include)
target_link_libraries(fgmcal_euler PUBLIC fgmcal::calib fgmcal::geomag fgmcal::robust fgmcal::dataset fgmcal::auxdata
  nlohmann_json::nlohmann_json PRIVATE fgmcal::warnings)
target_compile_options(fgmcal_euler PRIVATE $<$<CONFIG:Release>:-O3>)
