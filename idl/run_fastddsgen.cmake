# Runs fastddsgen over INPUTS into OUT_DIR; prints its log and fails the build if it fails.
file(MAKE_DIRECTORY ${OUT_DIR})
execute_process(
  COMMAND ${FASTDDSGEN} -replace -cs -d ${OUT_DIR} -I ${INCLUDE_DIR} ${INPUTS}
  RESULT_VARIABLE rc
  OUTPUT_VARIABLE out
  ERROR_VARIABLE out)
if(NOT rc EQUAL 0 OR out MATCHES "[Ee]rror")
  message(FATAL_ERROR "fastddsgen failed (${rc}):\n${out}")
endif()
