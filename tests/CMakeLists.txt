# GoogleTest suites, one folder per layer. Tests that read real data get KESTREL_SHARED_DATA.
include(GoogleTest)

add_subdirectory(runtime)
if(NOT KESTREL_RUNTIME_ONLY)
  add_subdirectory(trainer)
  add_subdirectory(tools)
endif()
add_subdirectory(firmware-sim)
add_subdirectory(fuzz)
