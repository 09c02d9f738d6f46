# fgmcal — in-flight calibration of a satellite fluxgate magnetometer.
cmake_minimum_required(VERSION 3.25)
project(fgmcal VERSION 0.1.0 LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

# Every build directory has the same layout: executables in <build>/bin.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

# Warnings are errors in CI (CI=true in the environment) or on request.
if(DEFINED ENV{CI} AND "$ENV{CI}" STREQUAL "true")
  set(_werror_default ON)
else()
  set(_werror_default OFF)
endif()
option(FGMCAL_WERROR "Treat compiler warnings as errors" ${_werror_default})
option(FGMCAL_BUILD_TESTS "Build the test suite" ON)
option(FGMCAL_BUILD_BENCH "Build the benchmarks (needs libbenchmark-dev, libgeographiclib-dev)" ON)

option(FGMCAL_FUZZ "Build the libFuzzer harnesses (clang): every library instrumented with ASan, UBSan and fuzzer coverage" OFF)
if(FGMCAL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "FGMCAL_FUZZ needs clang (CMAKE_CXX_COMPILER=clang++)")
  endif()
  # Line tables only: a crash's stack trace names file and line, at a fifth of full debug info's size.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -gline-tables-only)
  add_link_options(-fsanitize=address,undefined)
endif()

add_library(fgmcal_warnings INTERFACE)
target_compile_options(fgmcal_warnings INTERFACE -Wall -Wextra -Wpedantic
  $<$<BOOL:${FGMCAL_WERROR}>:-Werror>)
add_library(fgmcal::warnings ALIAS fgmcal_warnings)

# Where the read-only shared material of the project lives (tests only).
set(FGMCAL_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "The shared/ folder beside the project")

find_package(PkgConfig REQUIRED)
pkg_check_modules(ERFA REQUIRED IMPORTED_TARGET erfa)
find_package(OpenSSL 3 REQUIRED COMPONENTS Crypto)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(SQLiteCpp REQUIRED)
find_package(cppzmq REQUIRED)
find_package(Threads REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)   # the dashboard (fgmcal-web)

add_subdirectory(libs)
add_subdirectory(services)
add_subdirectory(tools)

if(FGMCAL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

install(DIRECTORY config/ DESTINATION share/fgmcal)
