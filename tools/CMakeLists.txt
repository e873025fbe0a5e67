# The `kestrel` command line. One file per subcommand under kestrel/; they are listed here and
# registered in kestrel/main.cc.
add_executable(kestrel
  kestrel/main.cc
  kestrel/cmd_train.cc
  kestrel/cmd_eval.cc
)
target_include_directories(kestrel PRIVATE "${PROJECT_SOURCE_DIR}")
target_compile_definitions(kestrel PRIVATE KESTREL_VERSION="${PROJECT_VERSION}")
target_link_libraries(kestrel PRIVATE CLI11::CLI11 nlohmann_json::nlohmann_json kestrel_progress kestrel_train
  kestrel_warnings)
