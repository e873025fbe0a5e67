# (filled in by the issues that build this layer)
kestrel_add_gtest(trainer_model_builder_test
  SOURCES model_builder_test.cc
  LIBS kestrel_model_builder kestrel_test_model
  LABELS trainer)
kestrel_add_gtest(trainer_test_model_test
  SOURCES test_model_test.cc
  LIBS kestrel_test_model opencv_core opencv_imgcodecs
  LABELS trainer)
