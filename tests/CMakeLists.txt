# Unit and accuracy tests (GoogleTest) in tests/unit, command-line tests (bash) in tests/cli.
#
# Tests labelled `slow` (the long accuracy runs: SLOW_UNIT_TESTS below, cli.bench_smoke) run in
# the Release suite; the sanitizer stage skips them (tools/check --sanitize: ctest -LE slow), since
# ASan multiplies their minutes by 3-5 and they exercise no code the rest of the suite does not.
include(GoogleTest)
set(SLOW_UNIT_TESTS
    ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_adaptive_vs_uniform.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_reference_accuracy.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_planar_mirrors.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_bead.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_narrow_band.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_smoothness.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_pole_shadow.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_weak_branches_accuracy.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_bounded_memory.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_absorbing_glass.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_media_energy.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_default_quality_accuracy.cpp)
file(GLOB UNIT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*.cpp)
list(REMOVE_ITEM UNIT_TEST_SOURCES ${SLOW_UNIT_TESTS})

# The test sources compile in unity batches of 8 (CMake's UNITY_BUILD): each batch parses the
# OpenVDB, GoogleTest and JSON headers and instantiates their templates once instead of 8 times.
# Measured (issue 31: CI within 40 minutes): the 50 test sources' objects, Release, 2 cores, no
# ccache, a soak running beside it at nice 19: 562 s of CPU (938 s wall) one by one, 259 s (422 s)
# in batches.
# A test file's helpers therefore need names of their own (or a shared header: expect_contains.h);
# -DCAUSTICS_UNITY_TESTS=OFF compiles them one by one (an edit then recompiles one file).
option(CAUSTICS_UNITY_TESTS "Compile the unit tests in unity batches" ON)

# The sanitizer build does not build what it does not run.
set(UNIT_TEST_TARGETS unit_tests)
if(NOT CAUSTICS_SANITIZE)
  list(APPEND UNIT_TEST_TARGETS slow_unit_tests)
endif()
foreach(target ${UNIT_TEST_TARGETS})
  if(target STREQUAL unit_tests)
    add_executable(${target} ${UNIT_TEST_SOURCES})
  else()
    add_executable(${target} ${SLOW_UNIT_TESTS})
  endif()
  set_target_properties(${target} PROPERTIES UNITY_BUILD ${CAUSTICS_UNITY_TESTS} UNITY_BUILD_BATCH_SIZE 8)
  target_link_libraries(${target} PRIVATE caustic_bake caustic_render caustic_benchlib CLI11::CLI11 GTest::gtest GTest::gtest_main)
  target_compile_definitions(${target} PRIVATE CAUSTICS_DATA_DIR="${CMAKE_SOURCE_DIR}/data"
                                               CAUSTICS_TEST_DATA_DIR="${CMAKE_SOURCE_DIR}/tests/data")
endforeach()
gtest_discover_tests(unit_tests DISCOVERY_TIMEOUT 60)
if(NOT CAUSTICS_SANITIZE)
  gtest_discover_tests(slow_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS slow)
endif()

file(GLOB CLI_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.sh)
foreach(script ${CLI_TESTS})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME cli.${name} COMMAND bash ${script})
  set_tests_properties(cli.${name} PROPERTIES ENVIRONMENT
    "CAUSTIC_BAKE=$<TARGET_FILE:caustic-bake>;CAUSTIC_RENDER=$<TARGET_FILE:caustic-render>;CAUSTIC_MERGE=$<TARGET_FILE:caustic-merge>;CAUSTICS_DATA_DIR=${CMAKE_SOURCE_DIR}/data")
endforeach()
set_tests_properties(cli.bench_smoke PROPERTIES LABELS slow)

# tools/bench's own logic (tools/caustic_bench/tests: the exit status from the verdicts, time and
# beams to error on the lower envelope, the ratios' text, the command line with the programs stubbed
# out), with pytest on the system Python (tools/setup installs python3-pytest); runs no program.
add_test(NAME bench.pytest
  COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider ${CMAKE_SOURCE_DIR}/tools/caustic_bench/tests)
set_tests_properties(bench.pytest PROPERTIES TIMEOUT 300 ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1")

# End to end with real Blender (tests/blender/blender_end_to_end.sh, the add-on
# tools/blender/caustic_vdb.py): label "blender" (ctest -L blender / -LE blender); skipped (exit 77)
# where blender is not installed. About 35 s on 2 cores.
add_test(NAME blender.end_to_end COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/blender/blender_end_to_end.sh)
set_tests_properties(blender.end_to_end PROPERTIES LABELS blender SKIP_RETURN_CODE 77 TIMEOUT 600
  ENVIRONMENT "CAUSTIC_BAKE=$<TARGET_FILE:caustic-bake>")

# A one-node Slurm cluster (Debian's slurm-wlm, started by the test in a network namespace of its
# own, stopped by process id) runs tools/slurm/submit: 3 frames x 4 shards and the merges, compared
# with local bakes byte for byte (tests/slurm/slurm_cluster.sh; label "slurm"; skipped, exit 77,
# where slurmctld or unshare is missing). About 30 s on 2 cores.
add_test(NAME slurm.cluster COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/slurm/slurm_cluster.sh)
set_tests_properties(slurm.cluster PROPERTIES LABELS slurm SKIP_RETURN_CODE 77 TIMEOUT 600 ENVIRONMENT
  "CAUSTIC_BAKE=$<TARGET_FILE:caustic-bake>;CAUSTIC_MERGE=$<TARGET_FILE:caustic-merge>;CAUSTICS_DATA_DIR=${CMAKE_SOURCE_DIR}/data;CAUSTICS_TOOLS=${CMAKE_SOURCE_DIR}/tools")
