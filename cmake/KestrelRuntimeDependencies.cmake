# What building the runtime needs besides a C++17 compiler: FlatBuffers' headers and gemmlowp's
# fixedpoint.h (header-only), exposed as the INTERFACE target kestrel_header_deps with just their
# include directory, so cross builds do not pull the host's /usr/include into the search path.
# flatc is found where the schema is compiled (schema/CMakeLists.txt). A program that uses the
# installed runtime needs none of these: the public headers include neither.
find_path(FLATBUFFERS_INCLUDE_DIR flatbuffers/flatbuffers.h REQUIRED NO_CMAKE_FIND_ROOT_PATH
          PATHS /usr/include)
find_path(GEMMLOWP_INCLUDE_DIR fixedpoint/fixedpoint.h REQUIRED NO_CMAKE_FIND_ROOT_PATH
          PATHS /usr/include/gemmlowp)

# Stage the header-only dependencies in the build tree: a cross compiler then sees exactly
# these headers and never the host's /usr/include.
set(KESTREL_STAGED_INCLUDE "${PROJECT_BINARY_DIR}/staged-include")
file(MAKE_DIRECTORY "${KESTREL_STAGED_INCLUDE}")
file(CREATE_LINK "${FLATBUFFERS_INCLUDE_DIR}/flatbuffers" "${KESTREL_STAGED_INCLUDE}/flatbuffers" SYMBOLIC)
file(CREATE_LINK "${GEMMLOWP_INCLUDE_DIR}" "${KESTREL_STAGED_INCLUDE}/gemmlowp" SYMBOLIC)

add_library(kestrel_header_deps INTERFACE)
target_include_directories(kestrel_header_deps SYSTEM INTERFACE "${KESTREL_STAGED_INCLUDE}")
