# Model writers (no libtorch).
kestrel_add_gtest(trainer_packed_weights_writer_test
  SOURCES packed_weights_writer_test.cc
  LIBS kestrel_model_file
  LABELS trainer)
kestrel_add_gtest(trainer_model_builder_test
  SOURCES model_builder_test.cc
  LIBS kestrel_model_file
  LABELS trainer)
kestrel_add_gtest(trainer_random_model_test
  SOURCES random_model_test.cc
  LIBS kestrel_model_file opencv_core opencv_imgcodecs
  LABELS trainer)

# Data side of the trainer (no libtorch): pose conventions, dataset loaders, batch loader, evaluation.
kestrel_add_gtest(trainer_pose_test SOURCES pose_test.cc LIBS kestrel_geometry opencv_imgproc LABELS trainer)
kestrel_add_gtest(trainer_dataset_test SOURCES dataset_test.cc validation_split_test.cc
  LIBS kestrel_data opencv_core opencv_imgcodecs LABELS trainer)
kestrel_add_gtest(trainer_lr_schedule_test SOURCES lr_schedule_test.cc LIBS kestrel_train_config LABELS trainer)
kestrel_add_gtest(trainer_input_config_test SOURCES input_config_test.cc LIBS kestrel_data LABELS trainer)
kestrel_add_gtest(trainer_batch_loader_test SOURCES batch_loader_test.cc view_synthesis_test.cc
  LIBS kestrel_data opencv_imgcodecs opencv_imgproc LABELS trainer)
# Imports of your own flight: a COLMAP model, a video with a pose log.
kestrel_add_gtest(trainer_import_test SOURCES colmap_import_test.cc video_import_test.cc
  LIBS kestrel_import nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs opencv_videoio LABELS trainer)
kestrel_add_gtest(trainer_checkpoint_selection_test SOURCES checkpoint_selection_test.cc LIBS kestrel_train LABELS trainer)
kestrel_add_gtest(trainer_eval_test SOURCES eval_test.cc LIBS kestrel_eval opencv_imgcodecs opencv_imgproc LABELS trainer)

# Model and training side (libtorch): each reuses kestrel_model's precompiled libtorch header.
kestrel_add_gtest(trainer_model_test SOURCES model_test.cc pretrained_test.cc
  LIBS kestrel_model nlohmann_json::nlohmann_json opencv_dnn LABELS trainer)
target_precompile_headers(trainer_model_test REUSE_FROM kestrel_model)
kestrel_add_gtest(trainer_train_test SOURCES train_test.cc LIBS kestrel_train LABELS trainer TIMEOUT 600)
target_precompile_headers(trainer_train_test REUSE_FROM kestrel_model)
# Data-parallel training: groups of two `kestrel train` processes on 127.0.0.1 (KESTREL_BIN_DIR).
kestrel_add_gtest(trainer_distributed_test SOURCES distributed_test.cc LIBS kestrel_train LABELS trainer TIMEOUT 900)
target_precompile_headers(trainer_distributed_test REUSE_FROM kestrel_model)
add_dependencies(trainer_distributed_test kestrel)

# Export side: the integer reference and golden vectors (no libtorch), calibration.
kestrel_add_gtest(trainer_integer_reference_test SOURCES integer_reference_test.cc
  LIBS kestrel_integer_reference kestrel_model_file LABELS trainer)
kestrel_add_gtest(trainer_calibration_test SOURCES calibration_test.cc export_covariance_test.cc LIBS kestrel_export LABELS trainer)

# kestrel experiments: the grid plan, and the smoke grid end to end (train, eval, export, compare, report).
kestrel_add_gtest(trainer_experiments_test SOURCES experiments_test.cc LIBS kestrel_experiments LABELS trainer
  TIMEOUT 600)
# Every operator kind of the schema in the random models, the integer reference and the ONNX
# export (docs/adding-an-operator.md).
kestrel_add_gtest(trainer_operator_completeness_test
  SOURCES operator_completeness_test.cc
  LIBS kestrel_model_file kestrel_integer_reference kestrel_onnx_export onnx_proto
  LABELS trainer)
