# kestrel_runtime: the onboard library. C++17, integer kernels, no heap, no exceptions, no RTTI,
# no iostream. It depends on the generated schema header, flatbuffers' headers and gemmlowp's
# fixedpoint.h only (DESIGN.md); tests/runtime/nm_check.cmake proves the no-heap rule on the archive.
add_library(kestrel_runtime STATIC
  src/crc32.cc
  src/interpreter.cc
  src/kernels/reference/conv2d.cc
  src/kernels/reference/copy_channels.cc
  src/kernels/reference/fully_connected.cc
  src/kernels/reference/kernel_table.cc
  src/kernels/reference/lstm_cell.cc
  src/kernels/reference/pose_output.cc
  src/kernels/reference/pool2d.cc
  src/memory_planner.cc
  src/model.cc
  src/model_stats.cc
  src/model_verifier.cc
  src/preprocess.cc
  src/session.cc
  src/status.cc
)
target_include_directories(kestrel_runtime PUBLIC include PRIVATE src)
target_link_libraries(kestrel_runtime
  PUBLIC kestrel_schema kestrel_header_deps
  PRIVATE kestrel_warnings kestrel_embedded_flags)
