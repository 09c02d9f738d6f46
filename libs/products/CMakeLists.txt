# fgmcal::products — the daily products (ICD §7): which days need one, their
# rows and flags, and the files (CDF, CSV, the calibration product); called
# by the products service and by `fgmcal products`.
add_library(fgmcal_products src/writer.cpp src/day.cpp src/files.cpp src/applicable.cpp)
add_library(fgmcal::products ALIAS fgmcal_products)
target_include_directories(fgmcal_products PUBLIC include)
target_link_libraries(fgmcal_products PUBLIC fgmcal::config fgmcal::store fgmcal::euler fgmcal::spline fgmcal::cdf
  PRIVATE fgmcal::calib fgmcal::dataset fgmcal::auxdata fgmcal::geomag fgmcal::robust fgmcal::core Threads::Threads fgmcal::warnings)
target_compile_options(fgmcal_products PRIVATE $<$<CONFIG:Release>:-O3>)
