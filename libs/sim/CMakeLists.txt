# fgmcal::sim — the mission simulator (orbit, attitude, field, instruments, faults).
add_library(fgmcal_sim src/scenario.cpp src/environment.cpp src/simulator.cpp)
add_library(fgmcal::sim ALIAS fgmcal_sim)
target_include_directories(fgmcal_sim PUBLIC include)
target_link_libraries(fgmcal_sim PUBLIC fgmcal::core fgmcal::auxdata fgmcal::telemetry fgmcal::geomag
  nlohmann_json::nlohmann_json PRIVATE fgmcal::config PkgConfig::ERFA fgmcal::warnings)
target_compile_options(fgmcal_sim PRIVATE $<$<CONFIG:Release>:-O3>)
