# Host support over the runtime, for the CLI, bench/, the tests and the trainer. Added from the
# top-level CMakeLists.txt before trainer/, because parts of it are needed in
# KESTREL_RUNTIME_ONLY builds too:
#   kestrel_host_session - load, measure, allocate, init (host_session.h); the runtime and the
#                          standard library only, so every build has it and the trainer may link it
#   kestrel_thread_pool  - the host's WorkerPool (std::thread); also for the runtime's
#                          threaded-kernel tests, so built wherever tests are
#   kestrel_host_support - timing summaries and kernel-table choice (--kernels, --threads) for the
#                          CLI and the benchmarks: host builds only
# Every target here depends on the runtime and the standard library only: the trainer may use
# them, and nothing here uses the trainer (docs/architecture.md, "The parts").
add_library(kestrel_host_session STATIC host_session.cc)
target_include_directories(kestrel_host_session PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_host_session PUBLIC kestrel_runtime PRIVATE kestrel_warnings)

if(KESTREL_BUILD_TESTS OR NOT KESTREL_RUNTIME_ONLY)
  find_package(Threads REQUIRED)
  add_library(kestrel_thread_pool STATIC thread_pool.cc)
  target_include_directories(kestrel_thread_pool PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(kestrel_thread_pool PUBLIC kestrel_runtime Threads::Threads PRIVATE kestrel_warnings)
endif()

if(NOT KESTREL_RUNTIME_ONLY)
  add_library(kestrel_host_support STATIC kernel_choice.cc timing.cc)
  target_include_directories(kestrel_host_support PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(kestrel_host_support PUBLIC kestrel_runtime kestrel_thread_pool PRIVATE kestrel_warnings)
endif()
