# Unit tests of the sensor gateway logic (rehab_gateway): block checks, re-framing, health counters.
if(NOT TARGET rehab_gateway)
  return()  # the sensor gateway is not part of this build
endif()
add_executable(test_gateway test_gateway.cpp)
target_link_libraries(test_gateway PRIVATE rehab_gateway GTest::gtest_main rehab_warnings)
gtest_discover_tests(test_gateway TEST_PREFIX "gateway." DISCOVERY_TIMEOUT 30)
