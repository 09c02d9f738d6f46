# fgmcal::bus — the versioned message schema between the services, over ZeroMQ.
add_library(fgmcal_bus src/bus.cpp src/payloads.cpp src/curve.cpp)
add_library(fgmcal::bus ALIAS fgmcal_bus)
target_include_directories(fgmcal_bus PUBLIC include)
target_link_libraries(fgmcal_bus PUBLIC cppzmq nlohmann_json::nlohmann_json Threads::Threads PRIVATE fgmcal::core spdlog::spdlog fgmcal::warnings)
