# The DDS Security material (rehab security) against openssl and Fast DDS; the launcher's pair check.
if(NOT TARGET rehab_system_cli)
  return()
endif()
add_executable(test_security test_pki.cpp)
target_link_libraries(test_security PRIVATE rehab_system_cli rehab_common GTest::gtest_main rehab_warnings)
gtest_discover_tests(test_security TEST_PREFIX "security." DISCOVERY_TIMEOUT 30)
