# Each ISA kernel file (runtime/src/kernels/optimized/kernels_*.cc) is compiled with its ISA's
# flags, so it must define exactly one external symbol, its table function: any other (an inline
# function or template with external linkage) could be merged by the linker with a copy from
# another file and run that ISA's instructions on a CPU without them.
#   cmake -DNM=nm -DOBJECTS="a.o;b.o" -P isa_objects_check.cmake
set(checked 0)
foreach(object IN LISTS OBJECTS)
  get_filename_component(name "${object}" NAME)
  if(NOT name MATCHES "^kernels_[a-z0-9_]+\\.cc\\.o(bj)?$")
    continue()
  endif()
  execute_process(COMMAND "${NM}" -C --defined-only --extern-only "${object}"
                  OUTPUT_VARIABLE symbols RESULT_VARIABLE status)
  if(NOT status EQUAL 0)
    message(FATAL_ERROR "${NM} failed on ${object}")
  endif()
  string(REGEX REPLACE "\n$" "" symbols "${symbols}")
  string(REPLACE "\n" ";" lines "${symbols}")
  list(LENGTH lines count)
  if(NOT count EQUAL 1 OR NOT symbols MATCHES " T kestrel::kernels::optimized::[A-Za-z0-9]+Kernels\\(\\)$")
    message(FATAL_ERROR "${name} must define only its kernel table function, defines:\n${symbols}")
  endif()
  math(EXPR checked "${checked} + 1")
endforeach()
message(STATUS "${checked} ISA kernel files define only their table function")
