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

# Packed weights and the optimised kernel tables (runtime/src/kernels/optimized/): the algorithm
# is written once (conv_driver.h, pool_driver.h) and each ISA file is compiled with that ISA's
# flags; select.cc picks a table from the CPU's features at run time. Targets other than x86-64
# and AArch64 (Cortex-M7) get the reference kernels only, and no file with intrinsics.
target_sources(kestrel_runtime PRIVATE
  src/kernels/packed_layout.cc
  src/kernels/optimized/select.cc
  src/packed_weights.cc
)
# kestrel_isa_source(FILE FLAG...): one ISA's kernel table, compiled with that ISA's flags only.
function(kestrel_isa_source file)
  target_sources(kestrel_runtime PRIVATE src/kernels/optimized/${file}.cc)
  set_source_files_properties(src/kernels/optimized/${file}.cc PROPERTIES COMPILE_OPTIONS "${ARGN}")
endfunction()
set(kestrel_isa_definitions)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  kestrel_isa_source(kernels_avx2 -mavx2)
  kestrel_isa_source(kernels_avx512_vnni -mavx512f -mavx512bw -mavx512vl -mavx512vnni)
  list(APPEND kestrel_isa_definitions KESTREL_HAVE_AVX2 KESTREL_HAVE_AVX512_VNNI)
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64)$")
  kestrel_isa_source(kernels_neon)
  kestrel_isa_source(kernels_neon_dot -march=armv8.2-a+dotprod)
  list(APPEND kestrel_isa_definitions KESTREL_HAVE_NEON KESTREL_HAVE_NEON_DOT)
endif()
set_source_files_properties(src/kernels/optimized/select.cc PROPERTIES COMPILE_DEFINITIONS "${kestrel_isa_definitions}")
