kestrel_add_gtest(runtime_preprocess_test
  SOURCES preprocess_test.cc
  LIBS kestrel_runtime
  LABELS runtime)
