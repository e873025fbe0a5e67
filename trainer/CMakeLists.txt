# The desktop trainer. Targets are split so that few translation units include libtorch:
#   kestrel_progress          - progress lines for long work
#   kestrel_model_spec        - the GoogLeNet architecture as data
#   kestrel_input_config      - the network input and its folded normalisation
#   kestrel_model_file        - model_file/: writes model files (FlatBuffers object API, packed
#                               weights) and random-weight models with realistic activations
#   kestrel_integer_reference - integer_reference/: the integer reference, golden vectors and the
#                               recording runtime session they are compared with
#   kestrel_geometry          - pose conventions (Eigen)
#   kestrel_labels            - the dataset label and camera files parsed from their bytes (Eigen, JSON)
#   kestrel_data, kestrel_eval, kestrel_train_config - datasets, metrics, plots, configuration (OpenCV)
#   kestrel_import            - datasets from a COLMAP reconstruction or a video with a pose log
#   kestrel_model, kestrel_train, kestrel_export      - the libtorch network, training, export/
#   kestrel_onnx_export       - onnx/: the model file as ONNX (float or QDQ int8)
# KESTREL_RUNTIME_ONLY builds (sanitizers, cross) use the libtorch-free writers and the integer
# reference for the runtime tests, and where Eigen and nlohmann_json are found (host builds) the
# label parsers for their fuzz targets; whatever needs OpenCV or libtorch sits in the
# if(NOT KESTREL_RUNTIME_ONLY) block below.

add_library(kestrel_progress STATIC util/progress.cc)
target_include_directories(kestrel_progress PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_progress PRIVATE kestrel_warnings)

# Crash-safe file writes (temporary, fsync, rename) for models, checkpoints, logs and plots.
add_library(kestrel_atomic_file STATIC util/atomic_file.cc)
target_include_directories(kestrel_atomic_file PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_atomic_file PRIVATE kestrel_warnings)

# The cores this process may use, and thread-count flags bounded by them.
add_library(kestrel_cores STATIC util/cores.cc)
target_include_directories(kestrel_cores PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_cores PRIVATE kestrel_warnings)

# The commands' check that no output is one of their inputs.
add_library(kestrel_output_paths STATIC util/output_paths.cc)
target_include_directories(kestrel_output_paths PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_output_paths PRIVATE kestrel_warnings)

add_library(kestrel_model_spec STATIC model/googlenet_spec.cc model/head_kind.cc model/network_size.cc)
target_include_directories(kestrel_model_spec PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_model_spec PRIVATE kestrel_warnings)

# The network input: size, normalisation and its fold into the runtime's preprocessing.
add_library(kestrel_input_config STATIC data/input_config.cc)
target_include_directories(kestrel_input_config PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_input_config PUBLIC kestrel_runtime PRIVATE kestrel_warnings)

# Model files: the builder (it verifies every file with the runtime before handing it out), the
# BLOCKED_16X4 weight copies for the optimised kernels, file I/O, and random-weight models.
add_library(kestrel_model_file STATIC model_file/model_builder.cc model_file/model_file.cc model_file/input_spec.cc
  model_file/packed_weights_writer.cc model_file/random_model.cc)
target_include_directories(kestrel_model_file PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_model_file
  PUBLIC kestrel_runtime kestrel_schema kestrel_input_config kestrel_model_spec
  PRIVATE kestrel_atomic_file kestrel_progress kestrel_warnings)

# Shares no kernel code with the runtime (integer_reference.h); golden.cc replays on the runtime.
add_library(kestrel_integer_reference STATIC integer_reference/integer_reference.cc integer_reference/golden.cc
  integer_reference/recording_session.cc)
target_include_directories(kestrel_integer_reference PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_integer_reference
  PUBLIC kestrel_schema kestrel_runtime kestrel_model_file kestrel_host_session PRIVATE kestrel_warnings)

if(TARGET Eigen3::Eigen AND TARGET nlohmann_json::nlohmann_json)
  add_library(kestrel_geometry STATIC geometry/pose.cc)
  target_include_directories(kestrel_geometry PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(kestrel_geometry PUBLIC Eigen3::Eigen PRIVATE kestrel_warnings)

  # The label files of every dataset format, split files and camera files, parsed from their
  # bytes (no OpenCV, no libtorch: tests/fuzz/ fuzzes them in the runtime-only fuzz preset).
  add_library(kestrel_labels STATIC data/label_parse.cc data/text_file.cc data/camera_intrinsics.cc)
  target_include_directories(kestrel_labels PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(kestrel_labels PUBLIC kestrel_geometry PRIVATE nlohmann_json::nlohmann_json kestrel_warnings)
endif()

if(NOT KESTREL_RUNTIME_ONLY)

  # Dataset loaders, input configuration, batch loader (OpenCV + runtime preprocessing).
  # libjpeg directly (OpenCV decodes through it too) to hear its warnings: data/jpeg_check.h.
  find_package(JPEG REQUIRED)
  add_library(kestrel_jpeg_check STATIC data/jpeg_check.cc)
  target_include_directories(kestrel_jpeg_check PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(kestrel_jpeg_check PRIVATE JPEG::JPEG kestrel_warnings)

  add_library(kestrel_data STATIC data/dataset.cc data/unknown_fill.cc data/view_synthesis.cc data/batch_loader.cc data/validation_split.cc)
  target_include_directories(kestrel_data PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(kestrel_data
    PUBLIC kestrel_labels kestrel_geometry kestrel_input_config kestrel_runtime
    PRIVATE kestrel_progress kestrel_jpeg_check opencv_core opencv_imgproc opencv_imgcodecs opencv_photo
            Threads::Threads nlohmann_json::nlohmann_json kestrel_warnings)

  # Every image a user gives is decoded through data/image_file.h: its size read from the header
  # (libpng, libjpeg: what OpenCV decodes with) and bounded before a pixel is decoded.
  find_package(PNG REQUIRED)
  add_library(kestrel_image_file STATIC data/image_file.cc)
  target_include_directories(kestrel_image_file PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(kestrel_image_file
    PUBLIC opencv_core
    PRIVATE kestrel_jpeg_check PNG::PNG JPEG::JPEG opencv_imgcodecs kestrel_warnings)
  target_link_libraries(kestrel_data PRIVATE kestrel_image_file)  # the loader, the batch loader, depth maps

  # Camera frames for the benchmarks and the ONNX tests: a folder of images, else the shared
  # 7-Scenes test frames, else synthetic ones.
  add_library(kestrel_camera_frames STATIC data/camera_frames.cc)
  target_include_directories(kestrel_camera_frames PUBLIC "${PROJECT_SOURCE_DIR}")
  target_compile_definitions(kestrel_camera_frames PRIVATE KESTREL_SHARED_DATA_DIR="${KESTREL_SHARED_DATA}")
  target_link_libraries(kestrel_camera_frames
    PUBLIC opencv_core
    PRIVATE kestrel_image_file opencv_imgcodecs opencv_imgproc kestrel_warnings)

  # Imports into Kestrel's pose list: COLMAP models (text and binary), video with a pose log.
  add_library(kestrel_import STATIC import/bad_rows.cc import/colmap_import.cc import/colmap_model.cc
    import/imported_dataset.cc import/pose_log.cc import/video_import.cc)
  target_include_directories(kestrel_import PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(kestrel_import
    PUBLIC kestrel_data kestrel_geometry
    PRIVATE kestrel_progress kestrel_atomic_file kestrel_image_file nlohmann_json::nlohmann_json opencv_core
            opencv_imgcodecs opencv_videoio kestrel_warnings)

  # Metrics, baselines, per-frame CSV, plots.
  add_library(kestrel_eval STATIC eval/metrics.cc eval/plots.cc)
  target_include_directories(kestrel_eval PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(kestrel_eval
    PUBLIC kestrel_data nlohmann_json::nlohmann_json
    PRIVATE kestrel_progress kestrel_atomic_file kestrel_image_file opencv_core opencv_imgproc opencv_imgcodecs kestrel_warnings)

  # The libtorch network (backbone, heads) and its pretrained initialisation. It owns the
  # precompiled libtorch header every other libtorch target reuses (REUSE_FROM kestrel_model):
  # libtorch's headers are most of each such TU's compile time.
  add_library(kestrel_model STATIC model/posenet.cc model/pretrained.cc)
  target_include_directories(kestrel_model PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(kestrel_model
    PUBLIC kestrel_model_spec kestrel_runtime torch
    PRIVATE opencv_core opencv_dnn kestrel_warnings)
  target_precompile_headers(kestrel_model PRIVATE <torch/torch.h>)

  # The training configuration and its JSON (no libtorch: the exporter and the tools read it too).
  add_library(kestrel_train_config STATIC train/train_config.cc train/distributed_settings.cc train/lr_schedule.cc
    train/presets.cc train/checkpoint_files.cc)
  target_include_directories(kestrel_train_config PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(kestrel_train_config
    PUBLIC kestrel_data kestrel_model_spec nlohmann_json::nlohmann_json PRIVATE kestrel_warnings)

  # Losses, checkpoints, prediction and the training loop; its public entry points
  # (train/trainer.h) are libtorch-free.
  add_library(kestrel_train STATIC
    train/checkpoint.cc train/checkpoint_selection.cc train/data_parallel.cc train/engine.cc train/loss.cc train/predictor.cc
    train/run_log.cc train/trainer.cc train/training_group.cc)
  target_include_directories(kestrel_train PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(kestrel_train
    PUBLIC kestrel_train_config kestrel_eval kestrel_model
    PRIVATE kestrel_data kestrel_progress kestrel_atomic_file kestrel_cores ${CMAKE_DL_LIBS} kestrel_warnings)
  target_precompile_headers(kestrel_train REUSE_FROM kestrel_model)
  # Data-parallel training on libtorch's c10d (train/training_group.cc). libtorch's targets
  # define USE_C10D_GLOO (and, in CUDA builds with NCCL, USE_C10D_NCCL); Gloo's headers come
  # from Debian's libgloo-dev (the library is inside libtorch). A CUDA libtorch whose targets do
  # not say USE_C10D_NCCL still gets the NCCL backend when nccl.h is found.
  find_path(KESTREL_GLOO_INCLUDE_DIR gloo/config.h REQUIRED)
  target_include_directories(kestrel_train SYSTEM PRIVATE "${KESTREL_GLOO_INCLUDE_DIR}")
  if(CAFFE2_USE_CUDA)
    find_path(KESTREL_NCCL_INCLUDE_DIR nccl.h HINTS "${CUDA_TOOLKIT_ROOT_DIR}/include")
    if(KESTREL_NCCL_INCLUDE_DIR)
      target_include_directories(kestrel_train SYSTEM PRIVATE "${KESTREL_NCCL_INCLUDE_DIR}")
      set_source_files_properties(train/training_group.cc PROPERTIES COMPILE_DEFINITIONS USE_C10D_NCCL)
    endif()
  endif()

  # export/: calibration, quantization, model export and golden vectors, and `kestrel compare`.
  add_library(kestrel_export STATIC export/calibration.cc export/compare.cc export/exporter.cc export/trained_run.cc)
  target_include_directories(kestrel_export PUBLIC "${PROJECT_SOURCE_DIR}")
  target_compile_definitions(kestrel_export PRIVATE KESTREL_PROJECT_VERSION="${PROJECT_VERSION}")
  target_link_libraries(kestrel_export
    PUBLIC kestrel_train kestrel_integer_reference kestrel_model_file
    PRIVATE kestrel_data kestrel_progress opencv_core opencv_imgcodecs kestrel_warnings)
  target_precompile_headers(kestrel_export REUSE_FROM kestrel_model)

  # `kestrel experiments`: the paper's ablation grid through the training, evaluation, export
  # and compare libraries, and its report (no libtorch in its own files).
  add_library(kestrel_experiments STATIC experiments/grid.cc experiments/runner.cc experiments/report.cc)
  target_include_directories(kestrel_experiments PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(kestrel_experiments
    PUBLIC kestrel_train kestrel_export nlohmann_json::nlohmann_json
    PRIVATE kestrel_eval kestrel_data kestrel_progress kestrel_atomic_file kestrel_warnings)

  # The model as ONNX (float, or QDQ int8 with Kestrel's quantization): interop
  # and the benchmark's peers (no libtorch)
  add_library(kestrel_onnx_export STATIC onnx/onnx_export.cc)
  target_include_directories(kestrel_onnx_export PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(kestrel_onnx_export
    PUBLIC kestrel_runtime
    PRIVATE kestrel_model_file onnx_proto kestrel_warnings)
endif()
