# kestrel_thread_pool: the host's WorkerPool (std::thread) for tools, tests and benchmarks. It is
# built even in KESTREL_RUNTIME_ONLY builds, because the runtime's threaded-kernel tests use it.
find_package(Threads REQUIRED)
add_library(kestrel_thread_pool STATIC thread_pool.cc)
target_include_directories(kestrel_thread_pool PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(kestrel_thread_pool PUBLIC kestrel_runtime Threads::Threads PRIVATE kestrel_warnings)
