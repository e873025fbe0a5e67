# Benchmarks (host only). kestrel_kernel_bench: per-kernel throughput on GoogLeNet's layer shapes
# against the measured int8 peak (bench/int8_peak.cc, compiled with the VNNI flags on x86-64 and
# run only where the CPU has them).
add_executable(kestrel_kernel_bench kernel_bench.cc int8_peak.cc)
target_include_directories(kestrel_kernel_bench PRIVATE "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_kernel_bench PRIVATE
  kestrel_runtime kestrel_thread_pool kestrel_model_spec kestrel_progress
  CLI11::CLI11 nlohmann_json::nlohmann_json kestrel_warnings)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set_source_files_properties(int8_peak.cc PROPERTIES COMPILE_OPTIONS "-mavx512f;-mavx512vnni")
endif()
