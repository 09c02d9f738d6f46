# fgmcal::pipeline — the four services as library classes.
add_library(fgmcal_pipeline src/services.cpp)
add_library(fgmcal::pipeline ALIAS fgmcal_pipeline)
target_include_directories(fgmcal_pipeline PUBLIC include)
target_link_libraries(fgmcal_pipeline PUBLIC fgmcal::config
  PRIVATE fgmcal::bus fgmcal::store fgmcal::euler fgmcal::calib fgmcal::telemetry spdlog::spdlog fgmcal::warnings)
target_compile_definitions(fgmcal_pipeline PRIVATE FGMCAL_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
