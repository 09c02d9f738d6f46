# fgmcal::invert — joint estimation of the Euler angles and a field model (section 3.2 of the source paper).
# config.cpp: the configuration; gather.cpp: MSS-1 and Swarm data with the selection;
# solver.cpp: the Gauss–Newton/IRLS solver (the one Eigen-heavy file); run.cpp: the typed
# report; outputs.cpp: the products and the report's JSON; synthetic.cpp: synthetic data for tests.
add_library(fgmcal_invert src/config.cpp src/gather.cpp src/solver.cpp src/run.cpp src/outputs.cpp src/synthetic.cpp)
add_library(fgmcal::invert ALIAS fgmcal_invert)
target_include_directories(fgmcal_invert PUBLIC include)
target_link_libraries(fgmcal_invert PUBLIC fgmcal::euler fgmcal::geomag fgmcal::robust Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE fgmcal::config fgmcal::calib fgmcal::auxdata fgmcal::dataset fgmcal::telemetry Threads::Threads fgmcal::warnings)
target_compile_options(fgmcal_invert PRIVATE $<$<CONFIG:Release>:-O3>)
