cmake_minimum_required(VERSION 3.25)
include("${CMAKE_CURRENT_LIST_DIR}/cmake/KestrelVersion.cmake")
project(kestrel VERSION ${KESTREL_VERSION} DESCRIPTION "CNN camera pose estimation: desktop trainer, onboard fixed-point runtime"
        LANGUAGES C CXX)

# KESTREL_RUNTIME_ONLY builds what runs onboard (schema, runtime, its tests, firmware-sim) and
# nothing that needs libtorch or OpenCV: the sanitizer preset and the cross builds use it, and it
# is the default when a parent project adds this repository (add_subdirectory, FetchContent),
# where the tests are off by default too (docs/integrating.md). Everything below is scoped to
# this directory: nothing global leaks into a parent.
if(PROJECT_IS_TOP_LEVEL)
  set(kestrel_default_runtime_only OFF)
else()
  set(kestrel_default_runtime_only ON)
endif()
option(KESTREL_RUNTIME_ONLY "Build only the runtime, its tests and firmware-sim" ${kestrel_default_runtime_only})
option(KESTREL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(KESTREL_TSAN "Build with ThreadSanitizer (the tsan preset: the runtime's thread-safety test)" OFF)
option(KESTREL_FUZZ "Build the libFuzzer targets (clang; the fuzz preset, tools/fuzz.sh)" OFF)
option(KESTREL_BUILD_TESTS "Build the GoogleTest suites" ${PROJECT_IS_TOP_LEVEL})
set(KESTREL_SHARED_DATA "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH
    "Real data shared by tests and benchmarks (7-Scenes frames, Cambridge labels)")

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bin")

list(APPEND CMAKE_MODULE_PATH "${PROJECT_SOURCE_DIR}/cmake")
include(KestrelCompileOptions)
include(KestrelDependencies)
include(KestrelTesting)

add_subdirectory(schema)
add_subdirectory(runtime)
# The host support over the runtime: its session helper and thread pool serve the trainer and the
# runtime tests too (tools/host/CMakeLists.txt says which part each build gets).
add_subdirectory(tools/host)
# In KESTREL_RUNTIME_ONLY builds trainer/ contributes only its libtorch-free model writers (the
# runtime tests build their models with them).
add_subdirectory(trainer)
if(NOT KESTREL_RUNTIME_ONLY)
  add_subdirectory(tools)
  add_subdirectory(bench)
endif()
add_subdirectory(mavlink)  # MAVLink v2 encoder and frame conversions beside the runtime
add_subdirectory(firmware-sim)

if(KESTREL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
