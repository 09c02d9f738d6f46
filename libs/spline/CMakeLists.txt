# fgmcal::spline — calibration parameters as B-splines in time, solved with
# Ceres. The only library that finds and links Ceres: its templates and
# headers stay out of every other translation unit.
find_package(Ceres 2.1 REQUIRED)
add_library(fgmcal_spline src/fit.cpp src/scalar_spline.cpp src/euler_spline.cpp src/linearized.cpp)
add_library(fgmcal::spline ALIAS fgmcal_spline)
target_include_directories(fgmcal_spline PUBLIC include)
target_link_libraries(fgmcal_spline PUBLIC fgmcal::euler fgmcal::calib fgmcal::dataset Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE Ceres::ceres fgmcal::robust fgmcal::core fgmcal::warnings)
target_compile_options(fgmcal_spline PRIVATE $<$<CONFIG:Release>:-O3>)
