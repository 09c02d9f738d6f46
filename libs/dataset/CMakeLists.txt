# fgmcal::dataset — decoded telemetry as time series per instrument.
add_library(fgmcal_dataset src/dataset.cpp)
add_library(fgmcal::dataset ALIAS fgmcal_dataset)
target_include_directories(fgmcal_dataset PUBLIC include)
target_link_libraries(fgmcal_dataset PUBLIC fgmcal::telemetry fgmcal::core PRIVATE fgmcal::warnings)
