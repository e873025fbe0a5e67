# flatc generates the C++ header for the model format at build time. The object API (--gen-object-api)
# is for host-side writers; the runtime only uses the zero-copy accessors and the Verifier.
find_program(FLATC_EXECUTABLE flatc REQUIRED NO_CMAKE_FIND_ROOT_PATH)
set(KESTREL_SCHEMA_OUT "${CMAKE_CURRENT_BINARY_DIR}/include/kestrel/schema")
set(KESTREL_SCHEMAS kestrel_model kestrel_golden)

set(generated_headers)
foreach(schema IN LISTS KESTREL_SCHEMAS)
  set(fbs "${CMAKE_CURRENT_SOURCE_DIR}/${schema}.fbs")
  set(header "${KESTREL_SCHEMA_OUT}/${schema}_generated.h")
  add_custom_command(
    OUTPUT "${header}"
    COMMAND "${FLATC_EXECUTABLE}" --cpp --scoped-enums --gen-object-api -o "${KESTREL_SCHEMA_OUT}" "${fbs}"
    DEPENDS "${fbs}"
    COMMENT "flatc: generating ${schema}_generated.h"
    VERBATIM)
  list(APPEND generated_headers "${header}")
endforeach()
add_custom_target(kestrel_schema_headers DEPENDS ${generated_headers})

add_library(kestrel_schema INTERFACE)
add_dependencies(kestrel_schema kestrel_schema_headers)
target_include_directories(kestrel_schema INTERFACE "${CMAKE_CURRENT_BINARY_DIR}/include")
target_link_libraries(kestrel_schema INTERFACE kestrel_header_deps)

# frame_stream_format.h: the raw frame stream's constants (docs/frame-stream.md), header-only and
# dependency-free; the writer (tools/synth) and firmware-sim's reader include it by path.
