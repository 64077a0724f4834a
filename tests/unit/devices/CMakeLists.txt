# The device protocols (tests/devices' fakes on the other end): the ScienceMode 2 codec against the
# sheet's vectors, the PC side against the fake device in virtual time, and the RehaStim 2 backend
# on a pseudo-terminal.
if(NOT TARGET rehab_fake_devices OR NOT TARGET rehab_stim_backends OR NOT TARGET rehab_robot_backends)
  return()
endif()
add_executable(test_devices test_sm2.cpp test_rehastim2.cpp test_sm4.cpp test_dynamixel.cpp test_cyton.cpp test_cia402.cpp)
target_link_libraries(test_devices PRIVATE GTest::gtest_main rehab_fake_devices rehab_stim_backends rehab_robot_backends rehab_serial
                      rehab_warnings)
gtest_discover_tests(test_devices TEST_PREFIX "devices." DISCOVERY_TIMEOUT 30)
