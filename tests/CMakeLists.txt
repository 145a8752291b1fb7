# Unit and accuracy tests (GoogleTest) in tests/unit, command-line tests (bash) in tests/cli.
include(GoogleTest)
file(GLOB UNIT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*.cpp)
add_executable(unit_tests ${UNIT_TEST_SOURCES})
target_link_libraries(unit_tests PRIVATE caustic_bake caustic_render caustic_benchlib GTest::gtest GTest::gtest_main)
target_compile_definitions(unit_tests PRIVATE CAUSTICS_DATA_DIR="${CMAKE_SOURCE_DIR}/data"
                                              CAUSTICS_TEST_DATA_DIR="${CMAKE_SOURCE_DIR}/tests/data")
gtest_discover_tests(unit_tests DISCOVERY_TIMEOUT 60)

file(GLOB CLI_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.sh)
foreach(script ${CLI_TESTS})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME cli.${name} COMMAND bash ${script})
  set_tests_properties(cli.${name} PROPERTIES ENVIRONMENT
    "CAUSTIC_BAKE=$<TARGET_FILE:caustic-bake>;CAUSTIC_RENDER=$<TARGET_FILE:caustic-render>;CAUSTICS_DATA_DIR=${CMAKE_SOURCE_DIR}/data")
endforeach()
