# Benchmarks: programs that measure, run by hand (they are not tests).
add_subdirectory(trainer)

# The peer benchmark (docs/benchmark.md; bench/run_peers.sh runs it):
#   kestrel_peer_runners - Kestrel, ONNX Runtime (node, peers/ort_server.js), OpenCV dnn and
#                          libtorch running one network (the tests use them too)
#   kestrel_peers        - the driver: interleaved timing, parity, cross-check, the report
add_library(kestrel_peer_runners STATIC
  peers/kestrel_peer.cc
  peers/opencv_peer.cc
  peers/ort_peer.cc
  peers/torch_peer.cc
)
target_include_directories(kestrel_peer_runners PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_peer_runners
  PUBLIC kestrel_bench_support kestrel_runtime nlohmann_json::nlohmann_json opencv_dnn opencv_core
  PRIVATE kestrel_onnx_export ${TORCH_LIBRARIES} kestrel_warnings)

add_executable(kestrel_peers peers/main.cc)
target_include_directories(kestrel_peers PRIVATE "${PROJECT_SOURCE_DIR}")
target_compile_definitions(kestrel_peers PRIVATE KESTREL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_peers PRIVATE kestrel_peer_runners CLI11::CLI11 kestrel_onnx_export kestrel_progress
  onnx_proto kestrel_warnings)
