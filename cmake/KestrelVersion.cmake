# The project's version, for the top-level project, the runtime configured on its own, and the
# installed package (KestrelRuntimeConfigVersion.cmake, kestrel-runtime.pc).
set(KESTREL_VERSION 0.1.0)
