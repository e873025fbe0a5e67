# firmware-sim: its parts (stream reader, deadline accounting, pose checks, heap counter, stack
# meter, fault injector), the executable end to end on generated models and streams, its fault
# injection, and the link check. The executable runs under the cross-compiling emulator when
# there is one.
# nlohmann-json is header-only: staged in the build tree as the runtime's header-only
# dependencies are (cmake/KestrelDependencies.cmake), so a cross build finds it without a target
# package and sees nothing else of the host's /usr/include.
find_path(NLOHMANN_JSON_INCLUDE_DIR nlohmann/json.hpp REQUIRED NO_CMAKE_FIND_ROOT_PATH PATHS /usr/include)
set(fw_sim_test_include "${CMAKE_CURRENT_BINARY_DIR}/staged-include")
file(MAKE_DIRECTORY "${fw_sim_test_include}")
file(CREATE_LINK "${NLOHMANN_JSON_INCLUDE_DIR}/nlohmann" "${fw_sim_test_include}/nlohmann" SYMBOLIC)
add_library(kestrel_fw_sim_test_json INTERFACE)
target_include_directories(kestrel_fw_sim_test_json SYSTEM INTERFACE "${fw_sim_test_include}")
list(JOIN CMAKE_CROSSCOMPILING_EMULATOR " " fw_sim_emulator)

function(kestrel_add_fw_sim_test name)
  kestrel_add_gtest(${name} ${ARGN})
  target_compile_definitions(${name} PRIVATE
    KESTREL_FW_SIM_EXECUTABLE="$<TARGET_FILE:kestrel-fw-sim>"
    KESTREL_FW_SIM_EMULATOR="${fw_sim_emulator}")
  target_link_libraries(${name} PRIVATE kestrel_fw_sim_test_json)
  add_dependencies(${name} kestrel-fw-sim)
endfunction()

kestrel_add_fw_sim_test(firmware_sim_parts_test
  SOURCES parts_test.cc stream_reader_test.cc
  LIBS kestrel_fw_sim kestrel_model_file
  LABELS firmware-sim)
kestrel_add_fw_sim_test(firmware_sim_run_test
  SOURCES fw_sim_run_test.cc fault_injection_test.cc
  LIBS kestrel_runtime kestrel_model_file
  LABELS firmware-sim)
if(NOT KESTREL_RUNTIME_ONLY)
  kestrel_add_fw_sim_test(firmware_sim_synth_test
    SOURCES synth_stream_test.cc
    LIBS kestrel_model_file
    LABELS firmware-sim)
  add_dependencies(firmware_sim_synth_test kestrel)
endif()

add_test(NAME firmware_sim_link_check
  COMMAND "${CMAKE_COMMAND}" -DNM=${CMAKE_NM} -DREADELF=${CMAKE_READELF} -DEXECUTABLE=$<TARGET_FILE:kestrel-fw-sim>
          -DSANITIZE=${KESTREL_SANITIZE} -P "${CMAKE_CURRENT_SOURCE_DIR}/link_check.cmake")
set_tests_properties(firmware_sim_link_check PROPERTIES LABELS firmware-sim)
# The MAVLink round trip: fw-sim --mavlink to node-mavlink (tests/mavlink/receive.js) on loopback.
kestrel_add_fw_sim_test(firmware_sim_mavlink_test
  SOURCES mavlink_round_trip_test.cc
  LIBS kestrel_model_file
  LABELS firmware-sim)
target_compile_definitions(firmware_sim_mavlink_test PRIVATE
  KESTREL_MAVLINK_PEER_DIR="${PROJECT_SOURCE_DIR}/tests/mavlink")
