# The desktop trainer. Targets are split so that few translation units include libtorch:
#   kestrel_geometry  - pose conventions (Eigen only)
# (the trainer issue adds the libtorch model, data and training targets here)
add_library(kestrel_geometry STATIC geometry/pose.cc)
target_include_directories(kestrel_geometry PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_geometry PUBLIC Eigen3::Eigen PRIVATE kestrel_warnings)
