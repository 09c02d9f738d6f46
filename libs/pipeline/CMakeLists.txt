# fgmcal::pipeline — the four services as library classes: service.cpp is the
# common base (loop, heartbeats, peers, stop flag); one file per service.
add_library(fgmcal_pipeline src/service.cpp src/ingest.cpp src/rebuild.cpp src/live_input.cpp src/scalar.cpp src/euler.cpp src/products.cpp)
add_library(fgmcal::pipeline ALIAS fgmcal_pipeline)
target_include_directories(fgmcal_pipeline PUBLIC include)
target_link_libraries(fgmcal_pipeline PUBLIC fgmcal::config fgmcal::bus fgmcal::store fgmcal::products fgmcal::euler
  fgmcal::calib CLI11::CLI11 spdlog::spdlog cppzmq
  fgmcal::telemetry PRIVATE fgmcal::spline fgmcal::auxdata fgmcal::dataset fgmcal::geomag fgmcal::core fgmcal::warnings)
