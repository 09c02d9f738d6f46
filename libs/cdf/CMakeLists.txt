# fgmcal::cdf — writing NASA Common Data Format files (version 3, single
# file, uncompressed, row-major, network encoding) from the CDF Internal
# Format Description: CDR, GDR, ADR/AEDR, zVDR, VXR, VVR.
add_library(fgmcal_cdf src/writer.cpp)
add_library(fgmcal::cdf ALIAS fgmcal_cdf)
target_include_directories(fgmcal_cdf PUBLIC include)
target_link_libraries(fgmcal_cdf PUBLIC fgmcal::core PRIVATE fgmcal::warnings)
