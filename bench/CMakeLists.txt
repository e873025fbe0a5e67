# Benchmarks: programs that measure, run by hand (they are not tests).
if(NOT KESTREL_RUNTIME_ONLY)
  add_subdirectory(trainer)
endif()
