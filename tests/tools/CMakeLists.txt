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
