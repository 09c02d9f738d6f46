# `fgmcal`: the command-line tools (one binary, one subcommand per capability).
add_executable(fgmcal
  main.cpp
  cmd_field.cpp
  cmd_orbit.cpp
  cmd_telemetry.cpp
  cmd_calibrate.cpp
  cmd_euler.cpp
  cmd_history.cpp
  cmd_pipeline.cpp
  cmd_replay.cpp
  cmd_invert.cpp
  cmd_products.cpp
  cmd_keygen.cpp
  cmd_verdict.cpp
  cmd_report.cpp
  cmd_store.cpp
  progress.cpp
  paths.cpp
)
target_link_libraries(fgmcal PRIVATE spdlog::spdlog fgmcal::report fgmcal::pipeline fgmcal::products fgmcal::bus fgmcal::config fgmcal::store fgmcal::invert fgmcal::euler fgmcal::spline fgmcal::calib fgmcal::dataset fgmcal::sim fgmcal::telemetry fgmcal::auxdata fgmcal::geomag fgmcal::core CLI11::CLI11 fgmcal::warnings)
install(TARGETS fgmcal RUNTIME DESTINATION bin)
add_dependencies(fgmcal fgmcal-ingest fgmcal-scalar fgmcal-euler fgmcal-products fgmcal-web)
