# fgmcal::config — the validated pipeline configuration.
add_library(fgmcal_config src/config.cpp)
add_library(fgmcal::config ALIAS fgmcal_config)
target_include_directories(fgmcal_config PUBLIC include)
target_link_libraries(fgmcal_config PUBLIC nlohmann_json::nlohmann_json PRIVATE fgmcal::core fgmcal::warnings)
