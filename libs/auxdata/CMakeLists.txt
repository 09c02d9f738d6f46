# fgmcal::auxdata — pre-flight file (ICD §6), geomagnetic indices and Swarm CSV (ICD §4).
add_library(fgmcal_auxdata src/preflight.cpp src/indices.cpp src/swarm.cpp)
add_library(fgmcal::auxdata ALIAS fgmcal_auxdata)
target_include_directories(fgmcal_auxdata PUBLIC include)
target_link_libraries(fgmcal_auxdata PUBLIC fgmcal::core nlohmann_json::nlohmann_json PRIVATE fgmcal::warnings)
