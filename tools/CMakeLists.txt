# kestrel_bench_support - timing summaries, kernel-table choice, frames and sessions for the
# benchmarks (kestrel bench, bench/peers)
add_library(kestrel_bench_support STATIC bench/bench_frames.cc bench/bench_session.cc bench/kernel_choice.cc
  bench/timing.cc)
target_include_directories(kestrel_bench_support PUBLIC "${PROJECT_SOURCE_DIR}")
target_compile_definitions(kestrel_bench_support PRIVATE KESTREL_SHARED_DATA_DIR="${KESTREL_SHARED_DATA}")
target_link_libraries(kestrel_bench_support
  PUBLIC kestrel_runtime kestrel_model_file kestrel_thread_pool opencv_core
  PRIVATE kestrel_image_file opencv_imgcodecs opencv_imgproc kestrel_warnings)

# The `kestrel` command line. One file per subcommand under kestrel/; they are listed here and
# registered in kestrel/main.cc.
add_subdirectory(synth)

# kestrel_demo - `kestrel demo`: synth, train, export, compare, firmware-sim in one run
add_library(kestrel_demo STATIC demo/demo.cc)
target_include_directories(kestrel_demo PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_demo PUBLIC nlohmann_json::nlohmann_json
  PRIVATE kestrel_synth kestrel_export kestrel_train kestrel_eval kestrel_atomic_file kestrel_cores kestrel_warnings)

add_executable(kestrel
  kestrel/cmd_bench.cc
  kestrel/cmd_compare.cc
  kestrel/cmd_demo.cc
  kestrel/cmd_eval.cc
  kestrel/cmd_experiments.cc
  kestrel/cmd_export.cc
  kestrel/cmd_golden.cc
  kestrel/cmd_import.cc
  kestrel/cmd_inspect.cc
  kestrel/cmd_onnx.cc
  kestrel/cmd_run.cc
  kestrel/cmd_stream.cc
  kestrel/cmd_synth.cc
  kestrel/cmd_testmodel.cc
  kestrel/cmd_train.cc
  kestrel/main.cc
)
target_include_directories(kestrel PRIVATE "${PROJECT_SOURCE_DIR}")
target_compile_definitions(kestrel PRIVATE KESTREL_VERSION="${PROJECT_VERSION}")
target_link_libraries(kestrel PRIVATE CLI11::CLI11 nlohmann_json::nlohmann_json kestrel_progress kestrel_warnings
  kestrel_runtime kestrel_model_file kestrel_synth kestrel_demo kestrel_train kestrel_export
  kestrel_experiments kestrel_import kestrel_output_paths kestrel_image_file kestrel_cores
  kestrel_onnx_export kestrel_bench_support opencv_core
  opencv_imgcodecs)
add_dependencies(kestrel kestrel-fw-sim)  # `kestrel demo` runs it
