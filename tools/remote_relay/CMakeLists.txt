# remote_relay: the clinic's one-way gateway to a remote monitoring station (deploy/remote_monitor.json).
add_executable(remote_relay main.cpp)
target_link_libraries(remote_relay PRIVATE rehab_common rehab_warnings)
