# fgmcal::invert — joint estimation of the Euler angles and a field model (section 3.2 of the source paper).
add_library(fgmcal_invert src/solver.cpp src/run.cpp src/synthetic.cpp)
add_library(fgmcal::invert ALIAS fgmcal_invert)
target_include_directories(fgmcal_invert PUBLIC include)
target_link_libraries(fgmcal_invert PUBLIC fgmcal::euler fgmcal::geomag Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE fgmcal::config fgmcal::calib fgmcal::auxdata fgmcal::dataset Threads::Threads fgmcal::warnings)
target_compile_options(fgmcal_invert PRIVATE $<$<CONFIG:Release>:-O3>)
