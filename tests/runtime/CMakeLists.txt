kestrel_add_gtest(runtime_preprocess_test
  SOURCES preprocess_test.cc preprocess_yuv_test.cc
  LIBS kestrel_runtime kestrel_thread_pool
  LABELS runtime)
kestrel_add_gtest(runtime_kernel_test
  SOURCES kernel_conv2d_test.cc kernel_copy_channels_test.cc kernel_fully_connected_test.cc kernel_lstm_cell_test.cc kernel_pool2d_test.cc kernel_pose_output_test.cc kernel_requantize_test.cc
  LIBS kestrel_runtime
  LABELS runtime)
kestrel_add_gtest(runtime_model_test
  SOURCES crc32_test.cc memory_planner_test.cc model_integrity_test.cc model_reverify_test.cc model_verifier_test.cc session_test.cc
  LIBS kestrel_runtime kestrel_model_file
  LABELS runtime)
# Its own binary: the firmware simulator's heap counter replaces its allocator.
kestrel_add_gtest(runtime_no_heap_test
  SOURCES no_heap_test.cc
  LIBS kestrel_runtime kestrel_model_file kestrel_heap_counter
  LABELS runtime)
add_test(NAME runtime_nm_check
  COMMAND "${CMAKE_COMMAND}" -DNM=${CMAKE_NM} -DARCHIVE=$<TARGET_FILE:kestrel_runtime>
          -P "${CMAKE_CURRENT_SOURCE_DIR}/nm_check.cmake")
set_tests_properties(runtime_nm_check PROPERTIES LABELS runtime)
kestrel_add_gtest(runtime_optimized_kernels_test
  SOURCES optimized_kernels_test.cc
  LIBS kestrel_runtime kestrel_thread_pool
  LABELS runtime)
# Whole networks on every kernel table and thread count against the integer reference, and the
# committed golden fixture (tests/fixtures/golden/): the aarch64 preset runs them under qemu.
kestrel_add_gtest(runtime_bit_accuracy_test
  SOURCES bit_accuracy_test.cc golden_fixture_test.cc
  LIBS kestrel_integer_reference kestrel_model_file kestrel_thread_pool
  LABELS runtime)
target_compile_definitions(runtime_bit_accuracy_test PRIVATE KESTREL_DEFAULT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
kestrel_add_gtest(runtime_packed_weights_test
  SOURCES packed_weights_test.cc
  LIBS kestrel_runtime
  LABELS runtime)
add_test(NAME runtime_isa_objects_define_only_their_table
  COMMAND "${CMAKE_COMMAND}" -DNM=${CMAKE_NM} "-DOBJECTS=$<TARGET_OBJECTS:kestrel_runtime>"
          -P "${CMAKE_CURRENT_SOURCE_DIR}/isa_objects_check.cmake")
set_tests_properties(runtime_isa_objects_define_only_their_table PROPERTIES LABELS runtime)
# The C API (kestrel/kestrel.h): its own binary, as it counts heap allocations.
kestrel_add_gtest(runtime_c_api_test
  SOURCES c_api_test.cc
  LIBS kestrel_runtime kestrel_model_file kestrel_heap_counter
  LABELS runtime)
find_package(Threads REQUIRED)
kestrel_add_gtest(runtime_session_threads_test
  SOURCES session_threads_test.cc
  LIBS kestrel_runtime kestrel_model_file Threads::Threads
  LABELS runtime)
# Every operator kind of the schema has its runtime parts (docs/adding-an-operator.md): it reads
# the runtime's internal operator table, so it sees runtime/src.
kestrel_add_gtest(runtime_operator_completeness_test
  SOURCES operator_completeness_test.cc
  LIBS kestrel_runtime
  LABELS runtime)
target_include_directories(runtime_operator_completeness_test PRIVATE "${PROJECT_SOURCE_DIR}/runtime/src")
