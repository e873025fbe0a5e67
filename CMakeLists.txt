cmake_minimum_required(VERSION 3.25)
project(kestrel VERSION 0.1.0 DESCRIPTION "CNN camera pose estimation: desktop trainer, onboard fixed-point runtime"
        LANGUAGES C CXX)

# KESTREL_RUNTIME_ONLY builds what runs onboard (schema, runtime, its tests, firmware-sim) and
# nothing that needs libtorch or OpenCV: the sanitizer preset and the cross builds use it.
option(KESTREL_RUNTIME_ONLY "Build only the runtime, its tests and firmware-sim" OFF)
option(KESTREL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(KESTREL_FUZZ "Build the libFuzzer targets (clang; the fuzz preset, tools/fuzz.sh)" OFF)
option(KESTREL_BUILD_TESTS "Build the GoogleTest suites" ON)
set(KESTREL_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH
    "Real data shared by tests and benchmarks (7-Scenes frames, Cambridge labels)")

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/bin")
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_SOURCE_DIR}/cmake")
include(KestrelCompileOptions)
include(KestrelDependencies)
include(KestrelTesting)

add_subdirectory(schema)
add_subdirectory(runtime)
if(KESTREL_BUILD_TESTS OR NOT KESTREL_RUNTIME_ONLY)
  add_subdirectory(tools/thread_pool)  # the host's WorkerPool, for tools and the threaded-kernel tests
endif()
# In KESTREL_RUNTIME_ONLY builds trainer/ contributes only its libtorch-free model writers (the
# runtime tests build their models with them).
add_subdirectory(trainer)
if(NOT KESTREL_RUNTIME_ONLY)
  add_subdirectory(tools)
  add_subdirectory(bench)
endif()
add_subdirectory(firmware-sim)

if(KESTREL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
