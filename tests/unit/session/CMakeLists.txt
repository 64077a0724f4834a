# Unit tests of the session library (protocols aan, oscs, hybrid; commands; configuration).
if(NOT TARGET rehab_session)
  return()  # the session library is not part of this build
endif()
add_executable(test_session
  test_session_config.cpp
  test_aan_state_machine.cpp
  test_session_aan.cpp
  test_session_commands.cpp
  test_session_oscs_hybrid.cpp
  test_calibration.cpp
  test_session_checkpoint.cpp
  test_input_watch.cpp)
target_link_libraries(test_session PRIVATE rehab_session GTest::gtest_main rehab_warnings)
target_compile_definitions(test_session PRIVATE
  REHAB_SESSION_DEPLOY_DIR="${CMAKE_SOURCE_DIR}/deploy/sessions")
gtest_discover_tests(test_session TEST_PREFIX "session." DISCOVERY_TIMEOUT 30)

# The session's outputs as the bridges' commands (needs the IDL's types).
if(TARGET rehab_session_commands)
  add_executable(test_bridge_commands test_bridge_commands.cpp)
  target_link_libraries(test_bridge_commands PRIVATE rehab_session_commands GTest::gtest_main rehab_warnings)
  gtest_discover_tests(test_bridge_commands TEST_PREFIX "session." DISCOVERY_TIMEOUT 30)
endif()
