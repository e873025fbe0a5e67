kestrel_add_gtest(runtime_preprocess_test
  SOURCES preprocess_test.cc
  LIBS kestrel_runtime
  LABELS runtime)
kestrel_add_gtest(runtime_kernel_test
  SOURCES kernel_conv2d_test.cc kernel_copy_channels_test.cc kernel_fully_connected_test.cc kernel_lstm_cell_test.cc kernel_pool2d_test.cc kernel_pose_output_test.cc kernel_requantize_test.cc
  LIBS kestrel_runtime
  LABELS runtime)
kestrel_add_gtest(runtime_optimized_kernels_test
  SOURCES optimized_kernels_test.cc
  LIBS kestrel_runtime kestrel_thread_pool
  LABELS runtime)
kestrel_add_gtest(runtime_packed_weights_test
  SOURCES packed_weights_test.cc
  LIBS kestrel_runtime
  LABELS runtime)
