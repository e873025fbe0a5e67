# The `kestrel` command line, run as a user runs it (KESTREL_BIN_DIR points at the binary).
kestrel_add_gtest(tools_model_tools_test
  SOURCES kestrel_model_tools_test.cc
  LIBS nlohmann_json::nlohmann_json kestrel_schema
  LABELS tools)
add_dependencies(tools_model_tools_test kestrel)
kestrel_add_gtest(synth_test
  SOURCES synth_render_test.cc synth_dataset_test.cc
  LIBS kestrel_synth kestrel_data
  LABELS tools)
# kestrel bench / kestrel onnx (the command line, through KESTREL_BIN_DIR) and the ONNX export
# run by the peers. ONNX Runtime checks run when bench/peers/node_modules holds onnxruntime-node
# (bench/run_peers.sh installs it) and are skipped otherwise.
kestrel_add_gtest(tools_bench_test
  SOURCES bench_command_test.cc onnx_export_test.cc
  LIBS kestrel_peer_runners kestrel_onnx_export kestrel_model_file kestrel_host_support kestrel_camera_frames onnx onnx_proto
       nlohmann_json::nlohmann_json
  LABELS tools)
add_dependencies(tools_bench_test kestrel)
kestrel_add_gtest(tools_thread_pool_test
  SOURCES thread_pool_test.cc
  LIBS kestrel_thread_pool
  LABELS tools)
kestrel_add_gtest(tools_host_session_test
  SOURCES host_session_test.cc
  LIBS kestrel_host_session kestrel_model_file
  LABELS tools)
# Crash safety (SIGKILL during train and export, damaged model files), bad datasets, training
# guards and size bounds, through the command line (docs/reliability.md).
find_package(ZLIB REQUIRED)  # crc32, for the PNG headers size_bounds_test.cc patches
kestrel_add_gtest(tools_reliability_test
  SOURCES crash_safety_test.cc bad_data_test.cc training_guards_test.cc size_bounds_test.cc
  LIBS kestrel_export kestrel_atomic_file kestrel_image_file kestrel_eval opencv_imgcodecs ZLIB::ZLIB
       nlohmann_json::nlohmann_json
  LABELS tools
  TIMEOUT 600)
target_precompile_headers(tools_reliability_test REUSE_FROM kestrel_model)
add_dependencies(tools_reliability_test kestrel)
# train -> export -> compare on real frames: 0 mismatched values.
kestrel_add_gtest(tools_export_compare_test
  SOURCES export_compare_test.cc
  LIBS nlohmann_json::nlohmann_json kestrel_model_file
  LABELS tools
  TIMEOUT 600)
add_dependencies(tools_export_compare_test kestrel)
# Your own flight: kestrel import, kestrel stream replayed by kestrel-fw-sim against kestrel
# compare, kestrel run --jsonl (the command line, through KESTREL_BIN_DIR).
kestrel_add_gtest(tools_own_flight_test
  SOURCES own_flight_test.cc
  LIBS nlohmann_json::nlohmann_json
  LABELS tools)
add_dependencies(tools_own_flight_test kestrel kestrel-fw-sim)
# The README's main command, kestrel demo, made small: every step, figures that agree.
kestrel_add_gtest(tools_demo_test
  SOURCES demo_test.cc
  LIBS nlohmann_json::nlohmann_json
  LABELS tools)
add_dependencies(tools_demo_test kestrel kestrel-fw-sim)
