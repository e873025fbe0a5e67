# Finds the Debian packages Kestrel builds on. Header-only pieces the runtime needs are exposed
# as INTERFACE targets with just their include directory, so cross builds do not pull the host's
# /usr/include into the search path.

find_program(FLATC_EXECUTABLE flatc REQUIRED NO_CMAKE_FIND_ROOT_PATH)
find_path(FLATBUFFERS_INCLUDE_DIR flatbuffers/flatbuffers.h REQUIRED NO_CMAKE_FIND_ROOT_PATH
          PATHS /usr/include)
find_path(GEMMLOWP_INCLUDE_DIR fixedpoint/fixedpoint.h REQUIRED NO_CMAKE_FIND_ROOT_PATH
          PATHS /usr/include/gemmlowp)

# Stage the header-only dependencies in the build tree: a cross compiler then sees exactly
# these headers and never the host's /usr/include.
set(KESTREL_STAGED_INCLUDE "${CMAKE_BINARY_DIR}/staged-include")
file(MAKE_DIRECTORY "${KESTREL_STAGED_INCLUDE}")
file(CREATE_LINK "${FLATBUFFERS_INCLUDE_DIR}/flatbuffers" "${KESTREL_STAGED_INCLUDE}/flatbuffers" SYMBOLIC)
file(CREATE_LINK "${GEMMLOWP_INCLUDE_DIR}" "${KESTREL_STAGED_INCLUDE}/gemmlowp" SYMBOLIC)

add_library(kestrel_header_deps INTERFACE)
target_include_directories(kestrel_header_deps SYSTEM INTERFACE "${KESTREL_STAGED_INCLUDE}")

if(NOT KESTREL_RUNTIME_ONLY)
  find_package(Eigen3 3.4 REQUIRED NO_MODULE)
  find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs videoio dnn)
  find_package(Torch REQUIRED)
  find_package(CLI11 2 REQUIRED)
  find_package(nlohmann_json 3 REQUIRED)
  find_package(Threads REQUIRED)
  # ONNX export (trainer/export/onnx_export.cc): Debian's libonnx-dev protobuf classes. Its
  # config names protobuf::libprotobuf without finding it, so Protobuf comes first.
  find_package(Protobuf REQUIRED)
  find_package(ONNX REQUIRED)
endif()

if(KESTREL_BUILD_TESTS)
  if(CMAKE_CROSSCOMPILING)
    # No GoogleTest package for the target architecture: build the sources Debian's libgtest-dev
    # ships, with the cross compiler (it provides GTest::gtest and GTest::gtest_main).
    set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
    set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
    add_subdirectory(/usr/src/googletest "${CMAKE_BINARY_DIR}/googletest" EXCLUDE_FROM_ALL)
  else()
    find_package(GTest REQUIRED)
  endif()
endif()
