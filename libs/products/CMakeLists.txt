# fgmcal::products — the daily calibrated product: which days need one, and
# writing it (called by the products service and by `fgmcal products`).
add_library(fgmcal_products src/writer.cpp)
add_library(fgmcal::products ALIAS fgmcal_products)
target_include_directories(fgmcal_products PUBLIC include)
target_link_libraries(fgmcal_products PUBLIC fgmcal::config fgmcal::store fgmcal::euler
  PRIVATE fgmcal::calib fgmcal::dataset fgmcal::auxdata fgmcal::geomag fgmcal::core fgmcal::warnings)
