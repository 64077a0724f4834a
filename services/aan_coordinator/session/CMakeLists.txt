# rehab_session: the session protocols (aan, oscs, hybrid), therapist commands and the audit trail.
# Pure logic: no DDS, no threads, no wall clock. The coordinator node and the validation harness
# drive it with session time and inputs.
add_library(rehab_session STATIC
  src/names.cpp
  src/session_config.cpp
  src/aan_state_machine.cpp
  src/calibration.cpp
  src/session.cpp
  src/input_watch.cpp)
target_include_directories(rehab_session PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rehab_session PUBLIC rehab_config PRIVATE rehab_warnings)

# rehab_session_commands: the session's outputs as the bridges' commands (the IDL's types): the one
# mapping the coordinator node, the validation rig and the closed-loop test share.
if(TARGET rehab_idl)
  add_library(rehab_session_commands STATIC src/commands.cpp)
  target_link_libraries(rehab_session_commands PUBLIC rehab_session rehab_idl PRIVATE rehab_warnings)
endif()
