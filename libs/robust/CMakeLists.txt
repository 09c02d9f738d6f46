# fgmcal::robust — the robust-estimation pieces every solver shares: median/MAD
# scale, Huber weights and loss, Huber-weighted normal equations with the
# sandwich covariance, and residual statistics with histograms.
add_library(fgmcal_robust src/robust.cpp src/stats.cpp)
add_library(fgmcal::robust ALIAS fgmcal_robust)
target_include_directories(fgmcal_robust PUBLIC include)
target_link_libraries(fgmcal_robust PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json PRIVATE fgmcal::warnings)
