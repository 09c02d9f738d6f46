# fgmcal::web — the dashboard server of fgmcal-web (cpp-httplib, Debian's
# libcpp-httplib-dev; the charts with Debian's libjs-dygraphs at run time).
add_library(fgmcal_web src/dashboard.cpp src/page.cpp)
add_library(fgmcal::web ALIAS fgmcal_web)
target_include_directories(fgmcal_web PUBLIC include)
target_link_libraries(fgmcal_web PUBLIC fgmcal::store nlohmann_json::nlohmann_json
  PRIVATE fgmcal::report fgmcal::telemetry fgmcal::core PkgConfig::HTTPLIB spdlog::spdlog Threads::Threads fgmcal::warnings)
