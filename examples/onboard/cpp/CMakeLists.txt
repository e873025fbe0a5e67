# The C++ example: links the installed runtime (cmake --install) through its CMake package.
#   cmake -S examples/onboard/cpp -B build-example-cpp -DCMAKE_PREFIX_PATH=PREFIX && cmake --build build-example-cpp
cmake_minimum_required(VERSION 3.25)
project(kestrel_example_cpp LANGUAGES CXX)

find_package(KestrelRuntime 0.1 REQUIRED)

add_executable(kestrel_example_cpp main.cc)
target_compile_options(kestrel_example_cpp PRIVATE -Wall -Wextra -Werror)
target_link_libraries(kestrel_example_cpp PRIVATE Kestrel::runtime)  # brings C++17
