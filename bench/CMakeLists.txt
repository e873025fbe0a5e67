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
  PUBLIC kestrel_host_support kestrel_camera_frames kestrel_host_session kestrel_runtime nlohmann_json::nlohmann_json opencv_dnn opencv_core
  PRIVATE kestrel_model_file kestrel_onnx_export ${TORCH_LIBRARIES} kestrel_warnings)

add_executable(kestrel_peers peers/main.cc)
target_include_directories(kestrel_peers PRIVATE "${PROJECT_SOURCE_DIR}")
target_compile_definitions(kestrel_peers PRIVATE KESTREL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_peers PRIVATE kestrel_peer_runners CLI11::CLI11 kestrel_onnx_export kestrel_progress
  kestrel_int8_peak onnx_proto kestrel_warnings)

# kestrel_int8_peak: the machine's int8 multiply-add peak (int8_peak.cc, compiled with the VNNI
# flags on x86-64 and run only where the CPU has them), for the two benchmarks below.
add_library(kestrel_int8_peak STATIC int8_peak.cc)
target_include_directories(kestrel_int8_peak PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_int8_peak PRIVATE kestrel_warnings)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  target_compile_options(kestrel_int8_peak PRIVATE -mavx512f -mavx512vnni)
endif()

# kestrel_kernel_bench: per-kernel throughput on GoogLeNet's layer shapes against that peak.
add_executable(kestrel_kernel_bench kernel_bench.cc)
target_include_directories(kestrel_kernel_bench PRIVATE "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_kernel_bench PRIVATE
  kestrel_runtime kestrel_thread_pool kestrel_model_spec kestrel_progress kestrel_int8_peak
  CLI11::CLI11 nlohmann_json::nlohmann_json kestrel_warnings)
