# Finds the Debian packages Kestrel builds on: the runtime's (KestrelRuntimeDependencies), then
# the trainer's and the tests'.

include(KestrelRuntimeDependencies)

if(NOT KESTREL_RUNTIME_ONLY)
  find_package(Eigen3 3.4 REQUIRED NO_MODULE)
  find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs photo videoio dnn)
  find_package(Torch REQUIRED)
  find_package(CLI11 2 REQUIRED)
  find_package(nlohmann_json 3 REQUIRED)
  find_package(Threads REQUIRED)
  # ONNX export (trainer/onnx/onnx_export.cc): Debian's libonnx-dev protobuf classes. Its
  # config names protobuf::libprotobuf without finding it, so Protobuf comes first.
  find_package(Protobuf REQUIRED)
  find_package(ONNX REQUIRED)
elseif(NOT CMAKE_CROSSCOMPILING)
  # The dataset label parsers (kestrel_labels: Eigen and nlohmann_json headers only) in the
  # runtime-only host builds, for their fuzz targets; the fuzz preset must have them.
  if(KESTREL_FUZZ)
    set(kestrel_labels_required REQUIRED)
  else()
    set(kestrel_labels_required QUIET)
  endif()
  find_package(Eigen3 3.4 ${kestrel_labels_required} NO_MODULE)
  find_package(nlohmann_json 3 ${kestrel_labels_required})
endif()

if(KESTREL_BUILD_TESTS)
  if(CMAKE_CROSSCOMPILING)
    # No GoogleTest package for the target architecture: build the sources Debian's libgtest-dev
    # ships, with the cross compiler (it provides GTest::gtest and GTest::gtest_main).
    set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
    set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
    add_subdirectory(/usr/src/googletest "${PROJECT_BINARY_DIR}/googletest" EXCLUDE_FROM_ALL)
  else()
    find_package(GTest REQUIRED)
  endif()
endif()
