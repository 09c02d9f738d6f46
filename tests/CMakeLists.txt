# Test tiers (ctest -L): unit (no files, no sockets), functional (files,
# one process or service), system (the whole pipeline).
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

# Each test of the executable is its own ctest entry.
function(fgmcal_test name label)
  fgmcal_test_executable(${name} ${ARGN})
  gtest_discover_tests(${name} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
endfunction()

# A suite whose tests share one expensive set-up (a simulated mission and a run
# on it, in SetUpTestSuite): one ctest entry, so the set-up runs once.
function(fgmcal_test_suite name label)
  fgmcal_test_executable(${name} ${ARGN})
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES LABELS ${label})
endfunction()

set(FGMCAL_TEST_LIBS fgmcal::core fgmcal::geomag)
fgmcal_test(test_core_unit unit
  unit/test_time.cpp unit/test_rotation.cpp unit/test_frames.cpp)
fgmcal_test(test_core_files functional functional/test_eop.cpp)
fgmcal_test(test_geomag_unit unit
  unit/test_synthesis.cpp unit/test_time_dependence.cpp unit/test_design.cpp)
fgmcal_test(test_geomag_reference functional
  functional/test_geomag_reference.cpp functional/test_model_files.cpp)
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
fgmcal_test(test_scalar_sim functional functional/test_scalar_sim.cpp)
set(FGMCAL_TEST_LIBS fgmcal::euler fgmcal::calib fgmcal::dataset fgmcal::sim)
fgmcal_test(test_euler_unit unit unit/test_euler_unit.cpp)
fgmcal_test(test_euler_sim functional functional/test_euler_sim.cpp)
fgmcal_test(test_cli_scalar_euler functional functional/test_cli_scalar_euler.cpp)
add_dependencies(test_cli_scalar_euler fgmcal)
set(FGMCAL_TEST_LIBS fgmcal::store)
fgmcal_test(test_store functional functional/test_store.cpp)
fgmcal_test(test_cli_history functional functional/test_cli_history.cpp)
target_link_libraries(test_cli_history PRIVATE fgmcal::sim)
add_dependencies(test_cli_history fgmcal)
set(FGMCAL_TEST_LIBS fgmcal::bus)
fgmcal_test(test_bus functional functional/test_bus.cpp functional/test_bus_payloads.cpp)
set(FGMCAL_TEST_LIBS fgmcal::config)
fgmcal_test(test_config functional functional/test_config.cpp functional/test_deploy_units.cpp)
set(FGMCAL_TEST_LIBS fgmcal::pipeline fgmcal::sim)
fgmcal_test(test_services_inprocess functional functional/test_services_inprocess.cpp)
add_dependencies(test_services_inprocess fgmcal-ingest fgmcal-scalar fgmcal-euler fgmcal-products)
fgmcal_test_suite(test_ingest_reliability functional functional/test_ingest_reliability.cpp)
set(FGMCAL_TEST_LIBS fgmcal::sim)
fgmcal_test(test_pipeline system system/test_pipeline.cpp)
add_dependencies(test_pipeline fgmcal)
set(FGMCAL_TEST_LIBS fgmcal::sim fgmcal::config fgmcal::store)
fgmcal_test(test_restart system system/test_restart.cpp)
add_dependencies(test_restart fgmcal)
set(FGMCAL_TEST_LIBS fgmcal::sim fgmcal::telemetry)
fgmcal_test(test_bad_input system system/test_bad_input.cpp)
set(FGMCAL_TEST_LIBS fgmcal::sim fgmcal::config fgmcal::store)
fgmcal_test(test_fault_injection system system/test_fault_injection.cpp)
add_dependencies(test_fault_injection fgmcal)
add_dependencies(test_bad_input fgmcal)
set(FGMCAL_TEST_LIBS fgmcal::invert fgmcal::core)
fgmcal_test(test_invert_unit unit unit/test_invert_solver.cpp)
set(FGMCAL_TEST_LIBS fgmcal::sim fgmcal::geomag)
fgmcal_test_suite(test_invert_sim functional functional/test_invert_sim.cpp)
add_dependencies(test_invert_sim fgmcal)
set(FGMCAL_TEST_LIBS fgmcal::sim)
fgmcal_test(test_invert_presets system system/test_invert_presets.cpp)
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
