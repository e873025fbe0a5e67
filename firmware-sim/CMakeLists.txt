# kestrel-fw-sim: the onboard computer around the runtime (docs/firmware-sim.md). It links only
# kestrel_runtime and the C/C++ basics (tests/firmware-sim/link_check.cmake proves it on the
# executable), follows the runtime's embedded rules (no exceptions, no RTTI, no iostream) and
# has only static memory, sized here at build time as a firmware image's sections are.
set(KESTREL_FW_SIM_ARENA_BYTES 4194304 CACHE STRING
    "Static arena of kestrel-fw-sim in bytes (the full GoogLeNet + LSTM model at 224 needs 1.02 MB)")
set(KESTREL_FW_SIM_MODEL_BYTES 16777216 CACHE STRING
    "Static, 64-byte aligned buffer the model file is read into (the full GoogLeNet + LSTM is 6.4 MB)")
set(KESTREL_FW_SIM_FRAME_BYTES 8388608 CACHE STRING
    "Static buffer for one camera frame (1920x1080 RGB is 6.2 MB)")
set(KESTREL_FW_SIM_MAX_FRAMES 65536 CACHE STRING
    "Frames whose latency and error are kept for the percentiles and medians")

# The allocation counter on its own: it replaces the allocator of whatever executable links it
# (counting only while a run asks it to); the runtime's no-heap test links it too.
add_library(kestrel_heap_counter STATIC heap_counter.cc)
target_include_directories(kestrel_heap_counter PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_heap_counter PRIVATE kestrel_warnings kestrel_embedded_flags)

# The simulator as a library, so the tests can check its parts (stream reader, deadline
# accounting, pose errors) directly.
add_library(kestrel_fw_sim STATIC
  bitflip_trials.cc
  deadline.cc
  fault_injector.cc
  frame_stream_reader.cc
  json_writer.cc
  mavlink_sender.cc
  pose_check.cc
  simulator.cc
  stack_meter.cc
)
target_include_directories(kestrel_fw_sim PUBLIC "${PROJECT_SOURCE_DIR}")
target_compile_definitions(kestrel_fw_sim PRIVATE
  KESTREL_FW_SIM_ARENA_BYTES=${KESTREL_FW_SIM_ARENA_BYTES}
  KESTREL_FW_SIM_MODEL_BYTES=${KESTREL_FW_SIM_MODEL_BYTES}
  KESTREL_FW_SIM_FRAME_BYTES=${KESTREL_FW_SIM_FRAME_BYTES}
  KESTREL_FW_SIM_MAX_FRAMES=${KESTREL_FW_SIM_MAX_FRAMES})
target_link_libraries(kestrel_fw_sim PUBLIC kestrel_runtime kestrel_mavlink kestrel_heap_counter PRIVATE kestrel_warnings
                                                                                    kestrel_embedded_flags)

add_executable(kestrel-fw-sim main.cc)
target_link_libraries(kestrel-fw-sim PRIVATE kestrel_fw_sim kestrel_warnings kestrel_embedded_flags)
