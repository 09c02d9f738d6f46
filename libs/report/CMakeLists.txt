# fgmcal::report — the calibration report (gnuplot figures, HTML, PDF, JSON
# tables) and the parameter series, trends and periodograms shared by
# `fgmcal trend`, the report and the dashboard.
add_library(fgmcal_report src/series.cpp src/history.cpp src/gnuplot.cpp src/report.cpp)
add_library(fgmcal::report ALIAS fgmcal_report)
target_include_directories(fgmcal_report PUBLIC include)
target_link_libraries(fgmcal_report PUBLIC fgmcal::store fgmcal::calib fgmcal::euler
  PRIVATE fgmcal::core fgmcal::warnings)
