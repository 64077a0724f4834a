# Fault tests: processes killed or frozen on purpose during a session, with the time to the
# actuators' safe state measured from a DDS observer's log.
add_executable(fault_observer fault_observer.cpp)
target_link_libraries(fault_observer PRIVATE rehab_common rehab_warnings)

find_program(REHAB_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
set(_fault_driver ${CMAKE_CURRENT_SOURCE_DIR}/bridge_failsafe_test.py)
# Three runs each here; the full matrix (--runs 20) is one command in tests/fault/README.md.
add_test(NAME fault.coordinator_kill
         COMMAND ${REHAB_PYTHON3} ${_fault_driver} --bin ${CMAKE_BINARY_DIR}/bin --src ${CMAKE_SOURCE_DIR}
                 --fault kill --runs 3)
add_test(NAME fault.coordinator_sigstop
         COMMAND ${REHAB_PYTHON3} ${_fault_driver} --bin ${CMAKE_BINARY_DIR}/bin --src ${CMAKE_SOURCE_DIR}
                 --fault sigstop --runs 3)
set_tests_properties(fault.coordinator_kill fault.coordinator_sigstop PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
# rehab estop from a separate process → every actuator safe (issue 7's bound: 50 ms), latched.
add_test(NAME fault.recorder_disk_full_pauses
         COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/disk_full_test.py --bin ${CMAKE_BINARY_DIR}/bin
                 --src ${CMAKE_SOURCE_DIR})
set_tests_properties(fault.recorder_disk_full_pauses PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
add_test(NAME fault.estop_latched
         COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/estop_test.py --bin ${CMAKE_BINARY_DIR}/bin
                 --src ${CMAKE_SOURCE_DIR} --runs 2)
set_tests_properties(fault.estop_latched PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
# The matrix injects faults through the hook: not in a build without it (REHAB_FAULT_INJECTION=OFF).
if(REHAB_FAULT_INJECTION)
  # The per-service fault matrix, reduced: every fault kind and every service at least once, and a restarted coordinator continuing its session (10 cells,
  # about 40 s each); the full matrix (50 cells) is one command in tests/fault/README.md.
  add_test(NAME fault.matrix_reduced
           COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/fault_matrix.py --bin ${CMAKE_BINARY_DIR}/bin
                   --src ${CMAKE_SOURCE_DIR} --cells reduced --json ${CMAKE_BINARY_DIR}/fault_matrix_reduced.json)
  set_tests_properties(fault.matrix_reduced PROPERTIES TIMEOUT 900 RUN_SERIAL TRUE)
endif()
