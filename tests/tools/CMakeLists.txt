# (filled in by the issues that build this layer)
kestrel_add_gtest(synth_test
  SOURCES synth_render_test.cc synth_dataset_test.cc
  LIBS kestrel_synth
  LABELS tools)
