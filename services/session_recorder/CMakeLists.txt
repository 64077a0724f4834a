# The MCAP library is in mcap/ (added by the root); this folder holds the DDS node. It hashes the
# recorded files the way the fuzzy service hashes its .fis files (FNV-1a 64).
add_executable(session_recorder src/main.cpp)
target_link_libraries(session_recorder PRIVATE rehab_mcap rehab_fuzzy rehab_idl_schemas rehab_common rehab_warnings)
