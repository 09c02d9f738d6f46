# fgmcal::core — time scales, reference frames, rotations (ERFA underneath),
# text and durable-file helpers, the version.
configure_file(version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/include/fgmcal/version.hpp @ONLY)
add_library(fgmcal_core
  src/time.cpp
  src/eop.cpp
  src/frames.cpp
  src/rotation.cpp
  src/files.cpp
  src/sha256.cpp
  src/memory.cpp
  src/paged.cpp
  src/endpoint.cpp
  src/json.cpp
  src/fault.cpp
)
add_library(fgmcal::core ALIAS fgmcal_core)
target_include_directories(fgmcal_core PUBLIC include ${CMAKE_CURRENT_BINARY_DIR}/include)
target_link_libraries(fgmcal_core PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json PRIVATE PkgConfig::ERFA OpenSSL::Crypto fgmcal::warnings)
