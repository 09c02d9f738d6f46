# fgmcal::web — the dashboard server of fgmcal-web (cpp-httplib, Debian's
# libcpp-httplib-dev; the charts with Debian's libjs-dygraphs at run time).
add_library(fgmcal_web src/dashboard.cpp src/edge.cpp src/page.cpp)
add_library(fgmcal::web ALIAS fgmcal_web)
target_include_directories(fgmcal_web PUBLIC include)
target_link_libraries(fgmcal_web PUBLIC fgmcal::store nlohmann_json::nlohmann_json
  PRIVATE fgmcal::report fgmcal::telemetry fgmcal::core PkgConfig::HTTPLIB spdlog::spdlog Threads::Threads fgmcal::warnings)
# GCC 12 at -O1 with the sanitizers (the asan preset) reports -Wmaybe-uninitialized inside
# libstdc++'s <regex>, which httplib.h uses: a false positive in the standard library's
# inlined code, not in this project's, so that one warning is off where httplib.h is included.
target_compile_options(fgmcal_web PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
