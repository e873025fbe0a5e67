# The `kestrel` command line. One file per subcommand under kestrel/; they are listed here and
# registered in kestrel/main.cc.
add_subdirectory(synth)

add_executable(kestrel
  kestrel/cmd_inspect.cc
  kestrel/cmd_run.cc
  kestrel/cmd_synth.cc
  kestrel/cmd_testmodel.cc
  kestrel/main.cc
)
target_include_directories(kestrel PRIVATE "${PROJECT_SOURCE_DIR}")
target_compile_definitions(kestrel PRIVATE KESTREL_VERSION="${PROJECT_VERSION}")
target_link_libraries(kestrel PRIVATE CLI11::CLI11 nlohmann_json::nlohmann_json kestrel_progress kestrel_warnings
  kestrel_runtime kestrel_model_builder kestrel_test_model kestrel_synth opencv_core opencv_imgcodecs)
