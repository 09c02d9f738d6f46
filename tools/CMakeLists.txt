add_subdirectory(fgmcal)
if(FGMCAL_BUILD_BENCH)
  add_subdirectory(bench)
endif()
