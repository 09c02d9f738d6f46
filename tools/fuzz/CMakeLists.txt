# The fuzz harnesses. Each is built twice: `<name>-replay` in every build (a
# main that replays files: the seed corpus and tests/fuzz/regressions run in
# the test suite), and, in a clang build with -DFGMCAL_FUZZ=ON, `<name>` linked
# with libFuzzer (tools/fuzz/run.sh SECONDS runs a campaign over all of them).
# name|library|source (fuzz_<source>.cpp; the name when absent)
set(FGMCAL_FUZZ_HARNESSES
  "packet_reader|telemetry"
  "shc|geomag"
  "cof|geomag"
  "kp|auxdata|indices"
  "dst|auxdata|indices"
  "omni2|auxdata|indices"
  "preflight|auxdata"
  "vires_csv|auxdata"
  "config|config"
  "bus|bus")
set(FGMCAL_FUZZ_TARGETS "")
foreach(entry ${FGMCAL_FUZZ_HARNESSES})
  string(REPLACE "|" ";" parts "${entry}")
  list(GET parts 0 name)
  list(GET parts 1 lib)
  list(LENGTH parts n)
  set(src ${name})
  if(n GREATER 2)
    list(GET parts 2 src)
  endif()
  add_executable(fuzz-${name}-replay fuzz_${src}.cpp replay_main.cpp)
  target_link_libraries(fuzz-${name}-replay PRIVATE fgmcal::${lib} fgmcal::warnings)
  if(FGMCAL_FUZZ)
    add_executable(fuzz-${name} fuzz_${src}.cpp)
    target_link_libraries(fuzz-${name} PRIVATE fgmcal::${lib} fgmcal::warnings)
    target_link_options(fuzz-${name} PRIVATE -fsanitize=fuzzer,address,undefined)
    list(APPEND FGMCAL_FUZZ_TARGETS fuzz-${name})
  endif()
endforeach()
if(FGMCAL_FUZZ)
  add_custom_target(fuzz_all DEPENDS ${FGMCAL_FUZZ_TARGETS})
endif()
