# Compile flags shared by every Kestrel target.

# A Kestrel project configured on its own builds Release unless told otherwise; inside a parent
# project the parent decides.
if(PROJECT_IS_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

# Integer kernels must give the same bits on every ISA: no contraction of a*b+c into FMA
# anywhere a float touches a result (the preprocessing and output stages are integer anyway).
add_compile_options(-ffp-contract=off)

if(KESTREL_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

if(KESTREL_TSAN)
  if(KESTREL_SANITIZE)
    message(FATAL_ERROR "ThreadSanitizer (KESTREL_TSAN) and AddressSanitizer (KESTREL_SANITIZE) do not combine")
  endif()
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

# libFuzzer's coverage instrumentation for everything; the fuzz targets link libFuzzer itself
# (tests/fuzz/CMakeLists.txt).
if(KESTREL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "KESTREL_FUZZ needs clang's libFuzzer (configure with the fuzz preset)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# kestrel_warnings: what all our own code compiles with.
add_library(kestrel_warnings INTERFACE)
target_compile_options(kestrel_warnings INTERFACE -Wall -Wextra -Werror)

# kestrel_embedded_flags: the onboard rules (docs/architecture.md, "The parts"): no exceptions, no RTTI.
add_library(kestrel_embedded_flags INTERFACE)
target_compile_options(kestrel_embedded_flags INTERFACE
  $<$<COMPILE_LANGUAGE:CXX>:-fno-exceptions -fno-rtti> -fno-asynchronous-unwind-tables)
