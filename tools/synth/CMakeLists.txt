# kestrel_synth - synthetic scenes: city generator, ray-cast renderer, flight paths, real
# trajectories, dataset writers (Cambridge / 7-Scenes layouts) and the raw frame stream.
add_library(kestrel_synth STATIC
  bvh.cc
  camera.cc
  city.cc
  dataset_writer.cc
  extra_views.cc
  flight.cc
  frame_stream.cc
  ground.cc
  material.cc
  pattern.cc
  random.cc
  renderer.cc
  scene.cc
  shapes.cc
  synth.cc
  trajectory.cc
)
target_include_directories(kestrel_synth PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_synth
  PUBLIC kestrel_geometry kestrel_runtime opencv_core opencv_imgproc opencv_imgcodecs Eigen3::Eigen
         nlohmann_json::nlohmann_json
  PRIVATE kestrel_progress Threads::Threads kestrel_warnings)
