# Fuzz targets (docs/reliability.md): each *_fuzz.cc defines LLVMFuzzerTestOneInput.
#  - KESTREL_FUZZ (the clang `fuzz` preset): fuzz_TARGET, linked with libFuzzer; tools/fuzz.sh runs them.
#  - every build with tests: fuzz_replay_TARGET, the same entry point behind a plain main(), and a
#    ctest that replays the committed corpus (corpus/TARGET/) through it, so the gcc build and the
#    ASan + UBSan preset check every seed and every regression input.
# The label-file targets need kestrel_labels (Eigen and nlohmann_json headers: every host build,
# not the cross builds); the fuzz preset requires them (cmake/KestrelDependencies.cmake).
set(kestrel_fuzz_targets model preprocess frame_stream)
set(kestrel_label_fuzz_targets seven_scenes_pose seven_scenes_split cambridge_labels pose_list camera_intrinsics)
if(TARGET kestrel_labels)
  list(APPEND kestrel_fuzz_targets ${kestrel_label_fuzz_targets})
endif()
foreach(target IN LISTS kestrel_fuzz_targets)
  if(KESTREL_FUZZ)
    add_executable(fuzz_${target} ${target}_fuzz.cc)
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
    set(executables fuzz_${target})
  else()
    set(executables)
  endif()
  if(KESTREL_BUILD_TESTS)
    add_executable(fuzz_replay_${target} ${target}_fuzz.cc fuzz_replay_main.cc)
    set_target_properties(fuzz_replay_${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/tests")
    list(APPEND executables fuzz_replay_${target})
    add_test(NAME fuzz_replay_${target}
             COMMAND fuzz_replay_${target} "${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target}")
    set_tests_properties(fuzz_replay_${target} PROPERTIES LABELS "fuzz;runtime" TIMEOUT 300)
  endif()
  if(target IN_LIST kestrel_label_fuzz_targets)
    set(libraries kestrel_labels)
  elseif(target STREQUAL "frame_stream")
    set(libraries kestrel_fw_sim)
  else()
    set(libraries kestrel_runtime)
  endif()
  foreach(executable IN LISTS executables)
    target_include_directories(${executable} PRIVATE "${PROJECT_SOURCE_DIR}")
    target_link_libraries(${executable} PRIVATE ${libraries} kestrel_warnings)
  endforeach()
endforeach()
