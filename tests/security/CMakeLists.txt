# The hostile-peer suite: every attack of the security review against the default (secured)
# deployment, from the same host and from another network namespace (root).
add_executable(hostile_peer hostile_peer.cpp)
target_link_libraries(hostile_peer PRIVATE rehab_common rehab_warnings)

find_program(REHAB_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
add_test(NAME security.hostile_peers
         COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/hostile_test.py ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR}
                 --json ${CMAKE_BINARY_DIR}/hostile_peers.json)
set_tests_properties(security.hostile_peers PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)
