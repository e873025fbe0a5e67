# kestrel_mavlink: poses out to a flight controller as MAVLink v2 ODOMETRY / VISION_POSITION_ESTIMATE
# frames, with the frame conversions (docs/mavlink.md). A library of its own beside the runtime, not
# inside it: it needs only the runtime's public headers (for kestrel::Pose) and follows the
# runtime's embedded rules (no heap, no exceptions, no RTTI).
add_library(kestrel_mavlink STATIC src/mavlink.cc src/frames.cc)
target_compile_features(kestrel_mavlink PUBLIC cxx_std_17)
target_include_directories(kestrel_mavlink PUBLIC "$<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>"
                                                  "$<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/runtime/include>")
target_link_libraries(kestrel_mavlink PRIVATE kestrel_warnings kestrel_embedded_flags)
