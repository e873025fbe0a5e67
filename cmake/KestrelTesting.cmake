# kestrel_add_gtest(NAME SOURCES src... [LIBS lib...] [LABELS label...] [TIMEOUT seconds])
# One GoogleTest executable, registered with ctest per test case (gtest_discover_tests), with
# KESTREL_SHARED_DATA, KESTREL_SOURCE_DIR and KESTREL_BIN_DIR (the executables) in its environment.
function(kestrel_add_gtest name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main kestrel_warnings)
  target_include_directories(${name} PRIVATE "${PROJECT_SOURCE_DIR}")  # tests/support/*.h
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/tests")
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  gtest_discover_tests(${name}
    DISCOVERY_TIMEOUT 60
    TEST_LIST ${name}_TESTS
    PROPERTIES
      TIMEOUT ${ARG_TIMEOUT}
      LABELS "${ARG_LABELS}")
  # The environment goes in through a ctest include file that runs after the discovered tests
  # are defined: gtest_discover_tests' PROPERTIES split a multi-variable ENVIRONMENT list into
  # separate arguments, so only its first variable would arrive.
  set(environment_file "${CMAKE_CURRENT_BINARY_DIR}/${name}_environment.cmake")
  file(WRITE "${environment_file}"
    "if(${name}_TESTS)\n"
    "  set_tests_properties(\${${name}_TESTS} PROPERTIES ENVIRONMENT\n"
    "    \"KESTREL_SHARED_DATA=${KESTREL_SHARED_DATA};KESTREL_SOURCE_DIR=${PROJECT_SOURCE_DIR};KESTREL_BIN_DIR=${PROJECT_BINARY_DIR}/bin\")\n"
    "endif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${environment_file}")
endfunction()
