# The C example: links the installed runtime (cmake --install) through its CMake package.
#   cmake -S examples/onboard/c -B build-example-c -DCMAKE_PREFIX_PATH=PREFIX && cmake --build build-example-c
cmake_minimum_required(VERSION 3.25)
project(kestrel_example_c LANGUAGES C CXX)  # CXX: the static runtime links with the C++ driver

find_package(KestrelRuntime 0.1 REQUIRED)

add_executable(kestrel_example_c main.c)
set_target_properties(kestrel_example_c PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(kestrel_example_c PRIVATE -Wall -Wextra -Werror)
target_link_libraries(kestrel_example_c PRIVATE Kestrel::runtime)
