# (filled in by the issues that build this layer)
kestrel_add_gtest(tools_thread_pool_test
  SOURCES thread_pool_test.cc
  LIBS kestrel_thread_pool
  LABELS tools)
