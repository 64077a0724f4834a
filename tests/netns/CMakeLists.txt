# Tests across network namespaces (root): hosts board, pc and monitor joined by veth pairs to a
# bridge in a namespace of their own; every test creates and removes its own.
add_executable(netns_probe netns_probe.cpp)
target_link_libraries(netns_probe PRIVATE rehab_common rehab_warnings)

find_program(REHAB_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
set(_netns_driver ${CMAKE_CURRENT_SOURCE_DIR}/netns_test.py)
set(_netns_args ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR})
add_test(NAME netns.session_three_hosts COMMAND ${REHAB_PYTHON3} ${_netns_driver} ${_netns_args} --test session)
add_test(NAME netns.link_cut_failsafe COMMAND ${REHAB_PYTHON3} ${_netns_driver} ${_netns_args} --test link-cut --cut down)
# The link stays up and the bridge drops every frame (this kernel has no sch_netem for `--cut netem`).
add_test(NAME netns.link_block_failsafe COMMAND ${REHAB_PYTHON3} ${_netns_driver} ${_netns_args} --test link-cut --cut block)
# A benchmark: prints the command hop's latency with security off and on; fails only when it
# cannot measure.
add_test(NAME netns.security_latency
         COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/security_latency.py ${_netns_args} --count 1000 --rounds 1)
set_tests_properties(netns.session_three_hosts netns.link_cut_failsafe netns.link_block_failsafe
                     netns.security_latency
                     PROPERTIES TIMEOUT 420 RUN_SERIAL TRUE)
# deploy/clinic.json: a monitoring station and two beds on hosts of their own (unicast discovery).
add_test(NAME netns.clinic_beds COMMAND ${REHAB_PYTHON3} ${_netns_driver} ${_netns_args} --test clinic)
set_tests_properties(netns.clinic_beds PROPERTIES TIMEOUT 420 RUN_SERIAL TRUE)
# deploy/remote_monitor.json: a remote station reaching the clinic only over TCP, read-only.
add_test(NAME netns.remote_monitor_tcp COMMAND ${REHAB_PYTHON3} ${_netns_driver} ${_netns_args} --test remote-tcp)
set_tests_properties(netns.remote_monitor_tcp PROPERTIES TIMEOUT 420 RUN_SERIAL TRUE)
