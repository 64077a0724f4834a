# Unit tests of rehab_config: strict JSON configuration loading and command-line parsing.
if(NOT TARGET rehab_config)
  return()  # the common library is not part of this build
endif()
add_executable(test_common test_config.cpp test_cli.cpp)
target_link_libraries(test_common PRIVATE rehab_config GTest::gtest_main rehab_warnings)
target_compile_definitions(test_common PRIVATE
  COMMON_TEST_WORK_DIR="${CMAKE_CURRENT_BINARY_DIR}")
gtest_discover_tests(test_common TEST_PREFIX "common." DISCOVERY_TIMEOUT 30)

# The fault hook and the topics' QoS (rehab_common, needs the generated types).
if(TARGET rehab_common)
  add_executable(test_fault_hook test_fault_hook.cpp test_dds_qos.cpp test_loop_latency.cpp test_dds_instances.cpp
                 test_change_gate.cpp test_cpu_affinity.cpp test_access.cpp)
  target_link_libraries(test_fault_hook PRIVATE rehab_common GTest::gtest_main rehab_warnings)
  gtest_discover_tests(test_fault_hook TEST_PREFIX "common." DISCOVERY_TIMEOUT 30)
endif()
