# The desktop trainer. Targets are split so that few translation units include libtorch:
#   kestrel_geometry  - pose conventions (Eigen only)
#   kestrel_progress  - progress lines for long work
#   kestrel_model_spec - the GoogLeNet architecture as data
# (the trainer issue adds the libtorch model, data and training targets here)
add_library(kestrel_geometry STATIC geometry/pose.cc)
target_include_directories(kestrel_geometry PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_geometry PUBLIC Eigen3::Eigen PRIVATE kestrel_warnings)

# kestrel_progress - progress lines for long work (no libtorch)
add_library(kestrel_progress STATIC util/progress.cc)
target_include_directories(kestrel_progress PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_progress PRIVATE kestrel_warnings)

# kestrel_model_spec - the GoogLeNet architecture as data (no libtorch)
add_library(kestrel_model_spec STATIC model/googlenet_spec.cc model/head_kind.cc)
target_include_directories(kestrel_model_spec PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_model_spec PRIVATE kestrel_warnings)

# kestrel_data - dataset loaders, input configuration, batch loader (OpenCV + runtime, no libtorch)
add_library(kestrel_data STATIC data/dataset.cc data/input_config.cc data/batch_loader.cc)
target_include_directories(kestrel_data PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_data
  PUBLIC kestrel_geometry kestrel_runtime
  PRIVATE opencv_core opencv_imgproc opencv_imgcodecs Threads::Threads kestrel_warnings)

# kestrel_eval - metrics, baselines, per-frame CSV, plots (OpenCV, no libtorch)
add_library(kestrel_eval STATIC eval/metrics.cc eval/plots.cc)
target_include_directories(kestrel_eval PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_eval
  PUBLIC kestrel_data nlohmann_json::nlohmann_json
  PRIVATE kestrel_progress opencv_core opencv_imgproc opencv_imgcodecs kestrel_warnings)

# kestrel_model - the libtorch network (backbone, heads) and its pretrained initialisation.
# It owns the precompiled libtorch header that every other libtorch target reuses
# (REUSE_FROM kestrel_model): libtorch's headers are most of each such TU's compile time.
add_library(kestrel_model STATIC model/posenet.cc model/pretrained.cc)
target_include_directories(kestrel_model PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_model
  PUBLIC kestrel_model_spec kestrel_runtime torch
  PRIVATE opencv_core opencv_dnn kestrel_warnings)
target_precompile_headers(kestrel_model PRIVATE <torch/torch.h>)

# kestrel_train_config - the training configuration and its JSON (no libtorch: the exporter and
# the tools read it too)
add_library(kestrel_train_config STATIC train/train_config.cc)
target_include_directories(kestrel_train_config PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_train_config
  PUBLIC kestrel_data kestrel_model_spec nlohmann_json::nlohmann_json PRIVATE kestrel_warnings)

# kestrel_train - losses, checkpoints, prediction and the training loop (libtorch); its public
# entry points (train/trainer.h) are libtorch-free.
add_library(kestrel_train STATIC
  train/checkpoint.cc train/engine.cc train/loss.cc train/predictor.cc train/trainer.cc)
target_include_directories(kestrel_train PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_train
  PUBLIC kestrel_train_config kestrel_eval kestrel_model
  PRIVATE kestrel_data kestrel_progress ${CMAKE_DL_LIBS} kestrel_warnings)
target_precompile_headers(kestrel_train REUSE_FROM kestrel_model)
