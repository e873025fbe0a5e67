# kestrel_add_gtest(NAME SOURCES src... [LIBS lib...] [LABELS label...] [TIMEOUT seconds])
# One GoogleTest executable, registered with ctest per test case (gtest_discover_tests), with
# KESTREL_SHARED_DATA and KESTREL_SOURCE_DIR in its environment.
function(kestrel_add_gtest name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main kestrel_warnings)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/tests")
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  gtest_discover_tests(${name}
    DISCOVERY_TIMEOUT 60
    PROPERTIES
      TIMEOUT ${ARG_TIMEOUT}
      LABELS "${ARG_LABELS}")
  # gtest_discover_tests passes each entry of a list-valued property on as a property of its own
  # (only the first variable would arrive), so a script that ctest runs after the discovered
  # tests are added sets the environment; discovery leaves their names in ${name}_TESTS.
  set(environment "KESTREL_SHARED_DATA=${KESTREL_SHARED_DATA}" "KESTREL_SOURCE_DIR=${CMAKE_SOURCE_DIR}"
                  "KESTREL_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
  set(environment_script "${CMAKE_CURRENT_BINARY_DIR}/${name}_environment.cmake")
  file(WRITE "${environment_script}" "set_tests_properties(\${${name}_TESTS} PROPERTIES ENVIRONMENT \"${environment}\")\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${environment_script}")
endfunction()
