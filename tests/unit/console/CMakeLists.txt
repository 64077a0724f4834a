# Unit tests of the console's pure library (credentials, outboxes, protocol, overview, EMG display).
add_executable(test_console test_console.cpp)
target_link_libraries(test_console PRIVATE rehab_console rehab_config GTest::gtest_main rehab_warnings)
gtest_discover_tests(test_console TEST_PREFIX "console." DISCOVERY_TIMEOUT 30)
