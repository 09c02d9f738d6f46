# Test tiers (ctest -L): unit (no files, no sockets), functional (files,
# one process or service), system (the whole pipeline).
# Cost (ctest -L long / -LE long): `long` marks the many-seed statistics, the
# month-long simulations and the long system tests (each ≥ 5 s in Release on the
# 2-core machine, 30 s and more under the sanitizers). The Release pass runs every
# test; the sanitizer pass of tools/run-tests.sh runs `-LE long`. Long tests carry a
# COST, so that `ctest -j` starts them first on a fresh build with no timing history.
find_package(GTest REQUIRED)
include(GoogleTest)

# One test executable with the libraries and paths every test uses.
function(fgmcal_test_executable name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE GTest::gtest_main fgmcal::warnings ${FGMCAL_TEST_LIBS})
  target_compile_definitions(${name} PRIVATE
    FGMCAL_SHARED_DATA_DIR="${FGMCAL_SHARED_DIR}/data"
    FGMCAL_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    FGMCAL_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
endfunction()

# Each test of the executable is its own ctest entry:
#   fgmcal_test(NAME TIER SOURCES… [LONG Suite.Test …])
# the tests named after LONG are labelled `long` as well as TIER (see the end of this file).
function(fgmcal_test name tier)
  cmake_parse_arguments(PARSE_ARGV 2 arg "" "" "LONG")
  fgmcal_test_executable(${name} ${arg_UNPARSED_ARGUMENTS})
  gtest_discover_tests(${name} PROPERTIES LABELS ${tier} DISCOVERY_TIMEOUT 60)
  foreach(t ${arg_LONG})
    set_property(GLOBAL APPEND PROPERTY FGMCAL_LONG_TESTS "${tier}|${t}")
  endforeach()
endfunction()

# A suite whose tests share one expensive set-up (a simulated mission and a run
# on it, in SetUpTestSuite): one ctest entry, so the set-up runs once.
#   fgmcal_test_suite(NAME TIER SOURCES… [LONG])
function(fgmcal_test_suite name tier)
  cmake_parse_arguments(PARSE_ARGV 2 arg "LONG" "" "")
  fgmcal_test_executable(${name} ${arg_UNPARSED_ARGUMENTS})
  add_test(NAME ${name} COMMAND ${name})
  if(arg_LONG)
    set_tests_properties(${name} PROPERTIES LABELS "${tier};long" COST 1000)
    set_property(GLOBAL APPEND PROPERTY FGMCAL_LONG_SUITES ${name})
  else()
    set_tests_properties(${name} PROPERTIES LABELS ${tier})
  endif()
endfunction()

set(FGMCAL_TEST_LIBS fgmcal::core fgmcal::geomag)
fgmcal_test(test_core_unit unit
  unit/test_time.cpp unit/test_rotation.cpp unit/test_frames.cpp unit/test_endpoint.cpp)
fgmcal_test(test_core_files functional functional/test_eop.cpp)
fgmcal_test(test_geomag_unit unit
  unit/test_synthesis.cpp unit/test_time_dependence.cpp unit/test_design.cpp)
fgmcal_test(test_geomag_reference functional
  functional/test_geomag_reference.cpp functional/test_model_files.cpp functional/test_along_track.cpp)
fgmcal_test(test_cli_field functional functional/test_cli_field.cpp)
set(FGMCAL_TEST_LIBS fgmcal::telemetry fgmcal::auxdata fgmcal::sim)
fgmcal_test(test_telemetry_unit unit unit/test_packets.cpp)
fgmcal_test(test_auxdata functional functional/test_indices.cpp functional/test_preflight_swarm.cpp)
fgmcal_test(test_simulator functional functional/test_simulator.cpp)
fgmcal_test(test_cli_simulate functional functional/test_cli_simulate.cpp)
add_dependencies(test_cli_simulate fgmcal)
add_dependencies(test_cli_field fgmcal)

set(FGMCAL_TEST_LIBS fgmcal::calib fgmcal::dataset fgmcal::sim)
fgmcal_test(test_calib_unit unit unit/test_scalar.cpp)
target_link_libraries(test_calib_unit PRIVATE fgmcal::robust)
fgmcal_test(test_scalar_sim functional functional/test_scalar_sim.cpp
  LONG ScalarOnSimulation.ReportedSigmaMatchesTheScatterOverTwentySeeds ScalarOnSimulation.LongSeriesTrendAndTemperatureCorrelation)
fgmcal_test(test_archive_load functional functional/test_archive_load.cpp)
set(FGMCAL_TEST_LIBS fgmcal::spline fgmcal::calib fgmcal::dataset)
fgmcal_test(test_spline_unit unit unit/test_scalar_spline.cpp unit/test_euler_columns.cpp
  LONG ScalarSpline.CloserToASmoothTruthThanDailyFitsWithHonestSigma)
set(FGMCAL_TEST_LIBS fgmcal::euler fgmcal::calib fgmcal::dataset fgmcal::sim)
fgmcal_test(test_euler_unit unit unit/test_euler_unit.cpp)
fgmcal_test(test_euler_sim functional functional/test_euler_sim.cpp
  LONG EulerOnSimulation.LocalTimePrecessionShowsInTheSeries EulerOnSimulation.SigmaIsHonestOverTenSeeds
  EulerOnSimulation.SigmaIsHonestWithUnmodelledFieldsOverTenSeeds)
target_link_libraries(test_euler_sim PRIVATE fgmcal::spline)
fgmcal_test(test_cli_scalar_euler functional functional/test_cli_scalar_euler.cpp)
add_dependencies(test_cli_scalar_euler fgmcal)
target_link_libraries(test_cli_scalar_euler PRIVATE fgmcal::spline fgmcal::store)
set(FGMCAL_TEST_LIBS fgmcal::store)
fgmcal_test(test_store functional functional/test_store.cpp)
fgmcal_test(test_cli_history functional functional/test_cli_history.cpp)
target_link_libraries(test_cli_history PRIVATE fgmcal::sim)
add_dependencies(test_cli_history fgmcal)
# One simulated history shared by the report tests (one ctest entry); gnuplot draws.
set(FGMCAL_TEST_LIBS fgmcal::sim)
fgmcal_test_suite(test_report functional functional/test_report.cpp)
add_dependencies(test_report fgmcal)
set(FGMCAL_TEST_LIBS fgmcal::bus)
fgmcal_test(test_bus functional functional/test_bus.cpp functional/test_bus_payloads.cpp)
set(FGMCAL_TEST_LIBS fgmcal::config)
fgmcal_test(test_config functional functional/test_config.cpp functional/test_deploy_units.cpp)
set(FGMCAL_TEST_LIBS fgmcal::pipeline fgmcal::sim)
fgmcal_test(test_day_index unit unit/test_day_index.cpp)
fgmcal_test(test_services_inprocess functional functional/test_services_inprocess.cpp)
add_dependencies(test_services_inprocess fgmcal-ingest fgmcal-scalar fgmcal-euler fgmcal-products)
fgmcal_test(test_midnight_jump functional functional/test_midnight_jump.cpp)
target_link_libraries(test_midnight_jump PRIVATE fgmcal::products fgmcal::spline fgmcal::calib fgmcal::dataset fgmcal::auxdata)
add_dependencies(test_midnight_jump fgmcal)
fgmcal_test_suite(test_ingest_reliability functional functional/test_ingest_reliability.cpp)
set(FGMCAL_TEST_LIBS fgmcal::products fgmcal::calib fgmcal::dataset fgmcal::sim)
fgmcal_test(test_applicable unit unit/test_applicable.cpp)
# One simulated day shared by the product tests (one ctest entry); jcdf is the reader.
fgmcal_test_suite(test_products functional functional/test_products.cpp)
set(FGMCAL_TEST_LIBS fgmcal::sim)
fgmcal_test(test_pipeline system system/test_pipeline.cpp)
add_dependencies(test_pipeline fgmcal)
set(FGMCAL_TEST_LIBS fgmcal::sim fgmcal::config fgmcal::store)
fgmcal_test(test_restart system system/test_restart.cpp LONG Restart.KillEveryServiceInTurnNothingLostOrRepeated)
add_dependencies(test_restart fgmcal)
fgmcal_test(test_dashboard system system/test_dashboard.cpp LONG Dashboard.BesideARunningPipelineShowsWhatTheHistoryHolds)
target_link_libraries(test_dashboard PRIVATE PkgConfig::HTTPLIB SQLiteCpp fgmcal::products)
# httplib.h: see libs/web/CMakeLists.txt (a false -Wmaybe-uninitialized in libstdc++'s <regex> under the sanitizers).
target_compile_options(test_dashboard PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
add_dependencies(test_dashboard fgmcal)
set(FGMCAL_TEST_LIBS fgmcal::sim fgmcal::telemetry)
fgmcal_test(test_bad_input system system/test_bad_input.cpp)
set(FGMCAL_TEST_LIBS fgmcal::sim fgmcal::config fgmcal::store)
fgmcal_test(test_fault_injection system system/test_fault_injection.cpp LONG FaultInjection.KillsLocksAndAFullDiskChangeNothing)
target_link_libraries(test_fault_injection PRIVATE fgmcal::core fgmcal::products)
add_dependencies(test_fault_injection fgmcal)
add_executable(test-zmq-peer support/zmq_peer.cpp)
target_link_libraries(test-zmq-peer PRIVATE libzmq)
set(FGMCAL_TEST_LIBS fgmcal::sim fgmcal::bus fgmcal::config fgmcal::store)
fgmcal_test(test_curve_netns system system/test_curve_netns.cpp)
set(FGMCAL_TEST_LIBS fgmcal::pipeline fgmcal::products fgmcal::store fgmcal::core)
# A pass of the independent simulator (../shared/tools/icd_sim.py), through the pipeline three ways.
fgmcal_test(test_icd_sim functional functional/test_icd_sim.cpp LONG
  IcdSimPass.WhatTheProductsApplyIsNeverWorseThanTheDailyFitsAndItsSigmaSaysSo)
target_link_libraries(test_icd_sim PRIVATE fgmcal::calib fgmcal::dataset fgmcal::auxdata fgmcal::sim)
fgmcal_test(test_schema_upgrade system system/test_schema_upgrade.cpp LONG SchemaUpgrade.EveryEarlierVersionMigratesAndKeepsItsHistory)
target_link_libraries(test_schema_upgrade PRIVATE SQLiteCpp)
add_dependencies(test_curve_netns fgmcal test-zmq-peer)
add_dependencies(test_bad_input fgmcal)
set(FGMCAL_TEST_LIBS fgmcal::invert fgmcal::core)
fgmcal_test(test_invert_unit unit unit/test_invert_solver.cpp)
set(FGMCAL_TEST_LIBS fgmcal::sim fgmcal::geomag)
fgmcal_test_suite(test_invert_sim functional functional/test_invert_sim.cpp LONG)
add_dependencies(test_invert_sim fgmcal)
set(FGMCAL_TEST_LIBS fgmcal::sim)
fgmcal_test(test_invert_presets system system/test_invert_presets.cpp LONG InvertPresets.FourPaperModelsGiveConsistentAngles)
add_dependencies(test_invert_presets fgmcal)

# The fuzz harnesses replay their regressions (inputs that once failed) and the
# seeds the project ships, in every build (the ASan build too).
set(_seeds_packet_reader "")
set(_seeds_shc ${CMAKE_SOURCE_DIR}/config/models/IGRF13.shc ${FGMCAL_SHARED_DIR}/data/models/SW_OPER_MCO_SHA_2D.shc)
set(_seeds_cof ${FGMCAL_SHARED_DIR}/data/models/WMM2025.COF)
set(_seeds_kp ${FGMCAL_SHARED_DIR}/data/indices/Kp_ap_Ap_SN_F107_2024-01.txt)
set(_seeds_dst ${FGMCAL_SHARED_DIR}/data/indices/SW_OPER_AUX_DST_2F_20160720T000000_20160722T055959_0001.DBL)
set(_seeds_omni2 ${FGMCAL_SHARED_DIR}/data/indices/omni2_2000_sample.dat ${FGMCAL_SHARED_DIR}/data/indices/omni2_2020_sample.dat)
set(_seeds_preflight "")
set(_seeds_vires_csv ${FGMCAL_SHARED_DIR}/data/swarm/SW_MAGA_LR_1B_20160101_0028-0059_vires.csv)
set(_seeds_config ${CMAKE_SOURCE_DIR}/config/mss1a.json)
set(_seeds_bus "")
foreach(h packet_reader shc cof kp dst omni2 preflight vires_csv config bus)
  add_test(NAME fuzz_replay_${h} COMMAND fuzz-${h}-replay ${CMAKE_SOURCE_DIR}/tests/fuzz/regressions/${h} ${_seeds_${h}})
  set_tests_properties(fuzz_replay_${h} PROPERTIES LABELS unit)
endforeach()

# The `long` label. Discovered tests get their properties when ctest reads the
# discovery files (gtest_discover_tests cannot pass a list of labels), so a file
# read after those sets LABELS "TIER;long" and a COST on each long test (the suites
# have theirs from fgmcal_test_suite); the test
# `LongLabels.EveryNamedTestExists` fails when a name here matches no test.
get_property(_long GLOBAL PROPERTY FGMCAL_LONG_TESTS)
set(_long_file "${CMAKE_CURRENT_BINARY_DIR}/long_tests.cmake")
set(_text "# Generated by tests/CMakeLists.txt: the tests labelled long.\n")
foreach(entry ${_long})
  string(REPLACE "|" ";" parts "${entry}")
  list(GET parts 0 tier)
  list(GET parts 1 test)
  string(APPEND _text "set_tests_properties([==[${test}]==] PROPERTIES LABELS \"${tier};long\" COST 1000)\n")
endforeach()
file(WRITE "${_long_file}" "${_text}")
set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${_long_file}")
get_property(_long_suites GLOBAL PROPERTY FGMCAL_LONG_SUITES)
list(LENGTH _long _long_tests)
list(LENGTH _long_suites _long_suites)
math(EXPR _long_count "${_long_tests} + ${_long_suites}")
add_test(NAME LongLabels.EveryNamedTestExists
  COMMAND sh -c "n=$(${CMAKE_CTEST_COMMAND} --test-dir '${CMAKE_BINARY_DIR}' -N -L long | sed -n 's/^Total Tests: //p'); \
echo \"tests labelled long: $n of the ${_long_count} named in tests/CMakeLists.txt\"; [ \"$n\" = ${_long_count} ]")
set_tests_properties(LongLabels.EveryNamedTestExists PROPERTIES LABELS unit)
