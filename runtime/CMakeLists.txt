# runtime/ configured on its own (cmake -S runtime) is a project of its own with schema/: it needs
# a C++17 compiler, flatc (the schema is compiled here), FlatBuffers' and gemmlowp's headers, and
# nothing of the trainer, the tools or the tests.
if(NOT TARGET kestrel_header_deps)
  cmake_minimum_required(VERSION 3.25)
  include("${CMAKE_CURRENT_LIST_DIR}/../cmake/KestrelVersion.cmake")
  project(kestrel_runtime VERSION ${KESTREL_VERSION} DESCRIPTION "Kestrel's onboard fixed-point pose runtime"
          LANGUAGES C CXX)
  list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_LIST_DIR}/../cmake")
  include(KestrelCompileOptions)
  include(KestrelRuntimeDependencies)
  add_subdirectory("${CMAKE_CURRENT_LIST_DIR}/../schema" schema)
endif()

# kestrel_runtime: the onboard library. C++17, integer kernels, no heap, no exceptions, no RTTI,
# no iostream. It depends on the generated schema header, flatbuffers' headers and gemmlowp's
# fixedpoint.h only (docs/architecture.md); tests/runtime/nm_check.cmake proves the no-heap rule on the archive.
add_library(kestrel_runtime STATIC
  src/c_api.cc
  src/check_support.cc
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
  src/ops/concat.cc
  src/ops/conv2d.cc
  src/ops/fully_connected.cc
  src/ops/lstm_cell.cc
  src/ops/operator_checker.cc
  src/ops/operators.cc
  src/ops/pool2d.cc
  src/ops/pose_output.cc
  src/ops/requantization.cc
  src/preprocess.cc
  src/session.cc
  src/status.cc
)
add_library(Kestrel::runtime ALIAS kestrel_runtime)
target_compile_features(kestrel_runtime PUBLIC cxx_std_17)
target_include_directories(kestrel_runtime PUBLIC "$<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>" PRIVATE src)
# The generated schema header and FlatBuffers' headers are for this tree only (the runtime's
# sources, and the trainer, tools and tests that read the tables); the installed package has
# neither.
target_link_libraries(kestrel_runtime
  PUBLIC $<BUILD_INTERFACE:kestrel_schema>
  PRIVATE $<BUILD_INTERFACE:kestrel_warnings> $<BUILD_INTERFACE:kestrel_embedded_flags>)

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

# The package: cmake --install puts the archive, the public headers, the CMake package
# (find_package(KestrelRuntime): Kestrel::runtime) and kestrel-runtime.pc under the prefix.
# Public are the headers a program needs for the C and the C++ API; none includes a generated,
# FlatBuffers or gemmlowp header (packed_weights.h, kernels/packed_layout.h and
# kernels/requantize.h stay in the tree, for the runtime's sources, the trainer and the tests).
target_sources(kestrel_runtime PUBLIC FILE_SET HEADERS BASE_DIRS include FILES
  include/kestrel/crc32.h
  include/kestrel/interpreter.h
  include/kestrel/kernels/kernel_types.h
  include/kestrel/kernels/reference.h
  include/kestrel/kernels/select.h
  include/kestrel/kestrel.h
  include/kestrel/memory_planner.h
  include/kestrel/model.h
  include/kestrel/model_stats.h
  include/kestrel/output_shapes.h
  include/kestrel/preprocess.h
  include/kestrel/session.h
  include/kestrel/status.h
  include/kestrel/worker_pool.h
)
set_target_properties(kestrel_runtime PROPERTIES EXPORT_NAME runtime)
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
set(kestrel_cmake_dir "${CMAKE_INSTALL_LIBDIR}/cmake/KestrelRuntime")
install(TARGETS kestrel_runtime EXPORT KestrelRuntimeTargets
  ARCHIVE DESTINATION "${CMAKE_INSTALL_LIBDIR}"
  FILE_SET HEADERS DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}"
  INCLUDES DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}")
install(EXPORT KestrelRuntimeTargets NAMESPACE Kestrel:: DESTINATION "${kestrel_cmake_dir}")
configure_package_config_file(KestrelRuntimeConfig.cmake.in "${CMAKE_CURRENT_BINARY_DIR}/KestrelRuntimeConfig.cmake"
  INSTALL_DESTINATION "${kestrel_cmake_dir}")
# 0.x: a minor version may change the API, so only the same minor version is compatible.
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/KestrelRuntimeConfigVersion.cmake"
  VERSION "${KESTREL_VERSION}" COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/KestrelRuntimeConfig.cmake"
              "${CMAKE_CURRENT_BINARY_DIR}/KestrelRuntimeConfigVersion.cmake"
  DESTINATION "${kestrel_cmake_dir}")
# pkg-config finds the prefix from the .pc file's own place, so `cmake --install --prefix P` works
# whatever prefix was configured.
file(RELATIVE_PATH kestrel_pc_prefix "/prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/prefix")
configure_file(kestrel-runtime.pc.in "${CMAKE_CURRENT_BINARY_DIR}/kestrel-runtime.pc" @ONLY)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/kestrel-runtime.pc" DESTINATION "${CMAKE_INSTALL_LIBDIR}/pkgconfig")
