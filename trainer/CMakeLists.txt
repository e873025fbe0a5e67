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
add_library(kestrel_model_spec STATIC model/googlenet_spec.cc)
target_include_directories(kestrel_model_spec PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_model_spec PRIVATE kestrel_warnings)

# kestrel_packed_weights_writer - adds BLOCKED_16X4 weight copies to a model being written (no libtorch)
add_library(kestrel_packed_weights_writer STATIC export/packed_weights_writer.cc)
target_include_directories(kestrel_packed_weights_writer PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_packed_weights_writer PUBLIC kestrel_runtime kestrel_schema PRIVATE kestrel_warnings)
