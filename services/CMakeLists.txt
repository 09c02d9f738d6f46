# The pipeline services: one binary each, a thin main over fgmcal::pipeline.
foreach(svc ingest scalar euler products)
  add_executable(fgmcal-${svc} ${svc}/main.cpp)
  target_link_libraries(fgmcal-${svc} PRIVATE fgmcal::pipeline fgmcal::warnings)
  install(TARGETS fgmcal-${svc} RUNTIME DESTINATION bin)
endforeach()
