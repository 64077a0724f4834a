# The session library is in session/ (added by the root); this folder holds the DDS node.
add_executable(aan_coordinator src/main.cpp)
target_link_libraries(aan_coordinator PRIVATE rehab_session_commands rehab_common rehab_warnings)
