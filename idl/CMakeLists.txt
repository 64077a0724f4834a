# Type support for every topic, generated at build time by fastddsgen (never committed), plus the
# IDL text of every type embedded for the recorder (MCAP schema encoding "omgidl").
find_program(FASTDDSGEN fastddsgen REQUIRED)

# rehab_generate_idl(<target> <idl files>)
# Runs fastddsgen once over all files (it also walks their includes, so one run avoids racing
# writers of the same output) into the build tree and builds the result into a static library.
# Files that define only enums/constants (no struct) produce no PubSubTypes files.
function(rehab_generate_idl target)
  set(out_dir ${CMAKE_CURRENT_BINARY_DIR}/gen)
  set(outs)
  set(sources)
  set(inputs)
  foreach(idl IN LISTS ARGN)
    get_filename_component(name ${idl} NAME_WE)
    file(READ ${CMAKE_CURRENT_SOURCE_DIR}/${idl} idl_text)
    list(APPEND outs ${out_dir}/${name}.h ${out_dir}/${name}.cxx)
    list(APPEND sources ${out_dir}/${name}.cxx)
    if(idl_text MATCHES "struct ")
      list(APPEND outs ${out_dir}/${name}PubSubTypes.h ${out_dir}/${name}PubSubTypes.cxx)
      list(APPEND sources ${out_dir}/${name}PubSubTypes.cxx)
    endif()
    list(APPEND inputs ${CMAKE_CURRENT_SOURCE_DIR}/${idl})
  endforeach()
  add_custom_command(
    OUTPUT ${outs}
    COMMAND ${CMAKE_COMMAND} -DFASTDDSGEN=${FASTDDSGEN} -DOUT_DIR=${out_dir}
            -DINCLUDE_DIR=${CMAKE_CURRENT_SOURCE_DIR} "-DINPUTS=${inputs}"
            -P ${CMAKE_CURRENT_SOURCE_DIR}/run_fastddsgen.cmake
    DEPENDS ${inputs} ${CMAKE_CURRENT_SOURCE_DIR}/run_fastddsgen.cmake
    COMMENT "fastddsgen: generating type support for ${target}"
    VERBATIM)
  add_library(${target} STATIC ${sources})
  target_include_directories(${target} SYSTEM PUBLIC ${out_dir})
  target_link_libraries(${target} PUBLIC fastrtps fastcdr)
  set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()

set(REHAB_IDL_FILES common.idl emg.idl robot.idl stimulation.idl pain.idl session.idl safety.idl sim.idl)
rehab_generate_idl(rehab_idl ${REHAB_IDL_FILES})

# Embedded schema text: each file with preprocessor lines removed, common.idl first, so every
# schema is self-contained for MCAP readers.
set(schema_cpp ${CMAKE_CURRENT_BINARY_DIR}/idl_schemas.cpp)
add_custom_command(
  OUTPUT ${schema_cpp}
  COMMAND ${CMAKE_COMMAND} -DOUT=${schema_cpp} -DSRC=${CMAKE_CURRENT_SOURCE_DIR}
          "-DFILES=${REHAB_IDL_FILES}" -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_schemas.cmake
  DEPENDS ${REHAB_IDL_FILES} embed_schemas.cmake
  COMMENT "embedding IDL schemas"
  VERBATIM)
add_library(rehab_idl_schemas STATIC ${schema_cpp})
target_include_directories(rehab_idl_schemas PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
