# The pipeline services: one binary each, a thin main over fgmcal::pipeline.
foreach(svc ingest scalar euler products)
  add_executable(fgmcal-${svc} ${svc}/main.cpp)
  target_link_libraries(fgmcal-${svc} PRIVATE fgmcal::pipeline fgmcal::warnings)
  install(TARGETS fgmcal-${svc} RUNTIME DESTINATION bin)
endforeach()

# The dashboard: read-only on the database, no bus.
add_executable(fgmcal-web web/main.cpp)
target_link_libraries(fgmcal-web PRIVATE fgmcal::web fgmcal::config fgmcal::core CLI11::CLI11 spdlog::spdlog Threads::Threads fgmcal::warnings)
install(TARGETS fgmcal-web RUNTIME DESTINATION bin)
