# fgmcal::store — the SQLite database of calibration state and parameter history.
add_library(fgmcal_store src/store.cpp)
add_library(fgmcal::store ALIAS fgmcal_store)
target_include_directories(fgmcal_store PUBLIC include)
target_link_libraries(fgmcal_store PUBLIC SQLiteCpp nlohmann_json::nlohmann_json PRIVATE fgmcal::core fgmcal::warnings)
