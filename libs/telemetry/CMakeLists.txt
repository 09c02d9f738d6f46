# fgmcal::telemetry — CCSDS packets of ICD §3 and the streaming reader.
add_library(fgmcal_telemetry src/packets.cpp src/reader.cpp)
add_library(fgmcal::telemetry ALIAS fgmcal_telemetry)
target_include_directories(fgmcal_telemetry PUBLIC include)
target_link_libraries(fgmcal_telemetry PUBLIC fgmcal::core PRIVATE Threads::Threads fgmcal::warnings)
target_compile_options(fgmcal_telemetry PRIVATE $<$<CONFIG:Release>:-O3>)
