# fgmcal::calib — the scalar calibration (estimator, pairing, daily runs, stability).
add_library(fgmcal_calib src/scalar.cpp src/pairing.cpp src/stability.cpp src/daily.cpp)
add_library(fgmcal::calib ALIAS fgmcal_calib)
target_include_directories(fgmcal_calib PUBLIC include)
target_link_libraries(fgmcal_calib PUBLIC fgmcal::dataset fgmcal::auxdata Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE fgmcal::robust fgmcal::warnings)
target_compile_options(fgmcal_calib PRIVATE $<$<CONFIG:Release>:-O3>)
