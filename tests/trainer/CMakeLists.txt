# (filled in by the issues that build this layer)
kestrel_add_gtest(trainer_model_builder_test
  SOURCES model_builder_test.cc
  LIBS kestrel_model_builder kestrel_test_model
  LABELS trainer)
