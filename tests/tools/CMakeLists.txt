# The `kestrel` command line, run as a user runs it (KESTREL_BIN_DIR points at the binary).
kestrel_add_gtest(tools_model_tools_test
  SOURCES kestrel_model_tools_test.cc
  LIBS nlohmann_json::nlohmann_json kestrel_schema
  LABELS tools)
add_dependencies(tools_model_tools_test kestrel)
kestrel_add_gtest(synth_test
  SOURCES synth_render_test.cc synth_dataset_test.cc
  LIBS kestrel_synth
  LABELS tools)
# kestrel bench / kestrel onnx (the command line, through KESTREL_BIN_DIR) and the ONNX export
# run by the peers. ONNX Runtime checks run when bench/peers/node_modules holds onnxruntime-node
# (bench/run_peers.sh installs it) and are skipped otherwise.
kestrel_add_gtest(tools_bench_test
  SOURCES bench_command_test.cc onnx_export_test.cc
  LIBS kestrel_peer_runners kestrel_onnx_export kestrel_test_model kestrel_bench_support onnx onnx_proto
       nlohmann_json::nlohmann_json
  LABELS tools)
add_dependencies(tools_bench_test kestrel)
# (gtest_discover_tests passes only the first ENVIRONMENT entry of kestrel_add_gtest through, so
# the paths these tests need are compiled in as the fallback for KESTREL_BIN_DIR / KESTREL_SOURCE_DIR.)
target_compile_definitions(tools_bench_test PRIVATE KESTREL_DEFAULT_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
  KESTREL_DEFAULT_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
kestrel_add_gtest(tools_thread_pool_test
  SOURCES thread_pool_test.cc
  LIBS kestrel_thread_pool
  LABELS tools)
# train -> export -> compare on real frames: 0 mismatched values.
kestrel_add_gtest(tools_export_compare_test
  SOURCES export_compare_test.cc
  LIBS nlohmann_json::nlohmann_json
  LABELS tools
  TIMEOUT 600)
add_dependencies(tools_export_compare_test kestrel)
