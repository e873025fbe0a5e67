# (filled in by the issues that build this layer)

# Data side of the trainer (no libtorch): pose conventions, dataset loaders, batch loader, evaluation.
kestrel_add_gtest(trainer_pose_test SOURCES pose_test.cc LIBS kestrel_geometry opencv_imgproc LABELS trainer)
kestrel_add_gtest(trainer_dataset_test SOURCES dataset_test.cc LIBS kestrel_data LABELS trainer)
kestrel_add_gtest(trainer_input_config_test SOURCES input_config_test.cc LIBS kestrel_data LABELS trainer)
kestrel_add_gtest(trainer_batch_loader_test SOURCES batch_loader_test.cc
  LIBS kestrel_data opencv_imgcodecs opencv_imgproc LABELS trainer)
kestrel_add_gtest(trainer_eval_test SOURCES eval_test.cc LIBS kestrel_eval opencv_imgcodecs opencv_imgproc LABELS trainer)
