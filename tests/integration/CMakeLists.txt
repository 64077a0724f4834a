# Multi-process tests over real DDS: each run takes a DDS domain and bed of its own.
find_program(REHAB_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
add_test(NAME integration.single_host_session
         COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/session_test.py
                 ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR})
foreach(mode bad-config ctrl-c two-sessions)
  add_test(NAME integration.launch_${mode}
           COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/launch_test.py
                   ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR} ${mode})
endforeach()
set_tests_properties(integration.single_host_session integration.launch_ctrl-c
                     integration.launch_two-sessions PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
