# The desktop trainer. Targets are split so that few translation units include libtorch:
#   kestrel_geometry  - pose conventions (Eigen only)
#   kestrel_progress  - progress lines for long work
#   kestrel_model_spec - the GoogLeNet architecture as data
#   kestrel_model_builder - writes model files (FlatBuffers object API, no libtorch)
#   kestrel_test_model - random-weight models with realistic activations (no libtorch)
# (the trainer issue adds the libtorch model, data and training targets here)
# KESTREL_RUNTIME_ONLY builds (sanitizers, cross) use the model writers for the runtime tests:
# whatever needs Eigen, OpenCV or libtorch goes inside if(NOT KESTREL_RUNTIME_ONLY).
if(NOT KESTREL_RUNTIME_ONLY)
add_library(kestrel_geometry STATIC geometry/pose.cc)
target_include_directories(kestrel_geometry PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_geometry PUBLIC Eigen3::Eigen PRIVATE kestrel_warnings)
endif()

# kestrel_progress - progress lines for long work (no libtorch)
add_library(kestrel_progress STATIC util/progress.cc)
target_include_directories(kestrel_progress PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_progress PRIVATE kestrel_warnings)

# kestrel_model_spec - the GoogLeNet architecture as data (no libtorch)
add_library(kestrel_model_spec STATIC model/googlenet_spec.cc)
target_include_directories(kestrel_model_spec PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_model_spec PRIVATE kestrel_warnings)

# kestrel_model_builder - writes model files; verifies them with the runtime before handing them out
add_library(kestrel_model_builder STATIC export/model_builder.cc export/model_file.cc)
target_include_directories(kestrel_model_builder PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_model_builder PUBLIC kestrel_runtime kestrel_schema PRIVATE kestrel_warnings)

# kestrel_test_model - test models from the GoogLeNet spec (or a tiny net), random weights
add_library(kestrel_test_model STATIC export/test_model.cc)
target_include_directories(kestrel_test_model PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_test_model
  PUBLIC kestrel_model_builder kestrel_model_spec
  PRIVATE kestrel_progress kestrel_warnings)

# kestrel_onnx_export - the model as ONNX (float, or QDQ int8 with Kestrel's quantization): interop
# and the benchmark's peers (no libtorch)
if(NOT KESTREL_RUNTIME_ONLY)
add_library(kestrel_onnx_export STATIC export/onnx_export.cc)
target_include_directories(kestrel_onnx_export PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_onnx_export
  PUBLIC kestrel_runtime
  PRIVATE kestrel_model_builder onnx_proto kestrel_warnings)
endif()
