# Benchmarks (timed CLIs printing the figures the issues ask for).
list(APPEND CMAKE_MODULE_PATH /usr/share/cmake/geographiclib)
find_package(GeographicLib REQUIRED)

add_executable(bench-synthesis bench_synthesis.cpp)
target_include_directories(bench-synthesis PRIVATE ${GeographicLib_INCLUDE_DIRS})
target_link_libraries(bench-synthesis PRIVATE fgmcal::geomag fgmcal::core ${GeographicLib_LIBRARIES} fgmcal::warnings)
target_compile_definitions(bench-synthesis PRIVATE FGMCAL_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

add_executable(bench-telemetry bench_telemetry.cpp)
target_link_libraries(bench-telemetry PRIVATE fgmcal::telemetry fgmcal::warnings)

add_executable(bench-scalar bench_scalar.cpp)
target_link_libraries(bench-scalar PRIVATE fgmcal::calib fgmcal::sim fgmcal::warnings)
target_compile_definitions(bench-scalar PRIVATE FGMCAL_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

add_executable(bench-euler bench_euler.cpp)
target_link_libraries(bench-euler PRIVATE fgmcal::euler fgmcal::sim fgmcal::warnings)
target_compile_definitions(bench-euler PRIVATE FGMCAL_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

add_executable(bench-invert bench_invert.cpp)
target_link_libraries(bench-invert PRIVATE fgmcal::invert fgmcal::geomag fgmcal::warnings)
target_compile_definitions(bench-invert PRIVATE FGMCAL_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

add_executable(bench-products bench_products.cpp)
target_link_libraries(bench-products PRIVATE fgmcal::products fgmcal::calib fgmcal::sim fgmcal::warnings)
target_compile_definitions(bench-products PRIVATE FGMCAL_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

add_executable(bench-spline bench_spline.cpp)
target_link_libraries(bench-spline PRIVATE fgmcal::spline fgmcal::dataset fgmcal::warnings)
