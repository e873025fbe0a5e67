# kestrel_peers: Kestrel against ONNX Runtime (node, bench/peers/ort_server.js), OpenCV dnn and
# libtorch on the same network (docs/benchmark.md; bench/run_peers.sh runs it).
add_executable(kestrel_peers
  peers/kestrel_peer.cc
  peers/main.cc
  peers/opencv_peer.cc
  peers/ort_peer.cc
  peers/torch_peer.cc
)
target_include_directories(kestrel_peers PRIVATE "${PROJECT_SOURCE_DIR}")
target_compile_definitions(kestrel_peers PRIVATE KESTREL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_peers PRIVATE CLI11::CLI11 nlohmann_json::nlohmann_json kestrel_bench_support
  kestrel_onnx_export kestrel_progress kestrel_runtime onnx_proto opencv_dnn opencv_core ${TORCH_LIBRARIES}
  kestrel_warnings)
