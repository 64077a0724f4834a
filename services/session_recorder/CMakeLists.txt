# The MCAP library is in mcap/ (added by the root); this folder holds the DDS node.
add_executable(session_recorder src/main.cpp)
target_link_libraries(session_recorder PRIVATE rehab_mcap rehab_idl_schemas rehab_common rehab_warnings)
