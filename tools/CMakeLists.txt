# tools/host/ (host support: session helper, thread pool, timing, kernel choice, camera frames) is
# added from the top-level CMakeLists.txt, since runtime-only builds need part of it.
add_subdirectory(synth)

# kestrel_demo - `kestrel demo`: synth, train, export, compare, firmware-sim in one run
add_library(kestrel_demo STATIC demo/demo.cc)
target_include_directories(kestrel_demo PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_demo PUBLIC nlohmann_json::nlohmann_json
  PRIVATE kestrel_synth kestrel_export kestrel_train kestrel_eval kestrel_atomic_file kestrel_cores kestrel_warnings)

# The `kestrel` command line. One file per subcommand under cli/; they are listed here and
# registered in cli/main.cc.
add_executable(kestrel
  cli/cmd_bench.cc
  cli/cmd_compare.cc
  cli/cmd_demo.cc
  cli/cmd_eval.cc
  cli/cmd_experiments.cc
  cli/cmd_export.cc
  cli/cmd_golden.cc
  cli/cmd_import.cc
  cli/cmd_inspect.cc
  cli/cmd_onnx.cc
  cli/cmd_run.cc
  cli/cmd_stream.cc
  cli/cmd_synth.cc
  cli/cmd_testmodel.cc
  cli/cmd_train.cc
  cli/main.cc
)
target_include_directories(kestrel PRIVATE "${PROJECT_SOURCE_DIR}")
target_compile_definitions(kestrel PRIVATE KESTREL_VERSION="${PROJECT_VERSION}")
target_link_libraries(kestrel PRIVATE CLI11::CLI11 nlohmann_json::nlohmann_json kestrel_progress kestrel_warnings
  kestrel_runtime kestrel_model_file kestrel_synth kestrel_demo kestrel_train kestrel_export
  kestrel_experiments kestrel_import kestrel_output_paths kestrel_image_file kestrel_cores
  kestrel_onnx_export kestrel_host_support kestrel_camera_frames kestrel_host_session opencv_core
  opencv_imgcodecs)
add_dependencies(kestrel kestrel-fw-sim)  # `kestrel demo` runs it
