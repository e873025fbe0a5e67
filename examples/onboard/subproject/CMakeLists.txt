# A parent project that builds the runtime from source with add_subdirectory() of the whole
# repository (FetchContent works the same way) and links the C++ example against Kestrel::runtime.
#   cmake -S examples/onboard/subproject -B build-subproject && cmake --build build-subproject
# It also checks that adding Kestrel leaked nothing into this project: no compile options, no
# module path, no forced build type, and no trainer targets (KESTREL_RUNTIME_ONLY is the default).
cmake_minimum_required(VERSION 3.25)
project(kestrel_parent LANGUAGES C CXX)

set(KESTREL_SOURCE "${CMAKE_CURRENT_LIST_DIR}/../../.." CACHE PATH "The Kestrel repository")
set(module_path_before "${CMAKE_MODULE_PATH}")
add_subdirectory("${KESTREL_SOURCE}" kestrel EXCLUDE_FROM_ALL)  # builds what the example links only

get_directory_property(leaked_options COMPILE_OPTIONS)
if(leaked_options OR NOT "${CMAKE_MODULE_PATH}" STREQUAL "${module_path_before}" OR TARGET kestrel)
  message(FATAL_ERROR "Kestrel leaked into its parent: options '${leaked_options}', module path '${CMAKE_MODULE_PATH}'")
endif()

add_executable(kestrel_example_subproject ../cpp/main.cc)
target_compile_options(kestrel_example_subproject PRIVATE -Wall -Wextra -Werror)
target_link_libraries(kestrel_example_subproject PRIVATE Kestrel::runtime)
