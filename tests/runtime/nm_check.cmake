# The no-heap rule on the archive itself: `nm -u` of libkestrel_runtime.a must name no allocator
# and nothing that throws. Run as: cmake -DNM=<nm> -DARCHIVE=<libkestrel_runtime.a> -P nm_check.cmake
execute_process(COMMAND "${NM}" -u "${ARCHIVE}" OUTPUT_VARIABLE undefined RESULT_VARIABLE result)
if(NOT result EQUAL 0)
  message(FATAL_ERROR "${NM} -u ${ARCHIVE} failed (${result})")
endif()
# malloc family and C++ allocation (_Znw*, _Zna*: operator new / new[]; _Zdl*, _Zda*: delete),
# exceptions (__cxa_throw, __cxa_allocate_exception).
set(forbidden "^(malloc|calloc|realloc|free|aligned_alloc|posix_memalign|memalign|_Znw.*|_Zna.*|_Zdl.*|_Zda.*|__cxa_throw|__cxa_allocate_exception)$")
string(REPLACE "\n" ";" lines "${undefined}")
set(found "")
foreach(line IN LISTS lines)
  string(STRIP "${line}" line)
  string(REGEX REPLACE "^U[ \t]+" "" symbol "${line}")
  if(symbol MATCHES "${forbidden}")
    list(APPEND found "${symbol}")
  endif()
endforeach()
if(found)
  list(REMOVE_DUPLICATES found)
  message(FATAL_ERROR "libkestrel_runtime.a needs the heap or exceptions: ${found}")
endif()
message(STATUS "nm -u ${ARCHIVE}: no allocator, no exceptions")
