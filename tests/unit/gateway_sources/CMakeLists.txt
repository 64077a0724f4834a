# Unit tests of the gateway's EMG sources (recorded-file replay in virtual time), the checks a
# source's blocks go through, the gateway health verdict, and the feature service's FeatureNode.
add_executable(test_gateway_sources
  test_file_source.cpp
  test_source_checks.cpp)
target_link_libraries(test_gateway_sources PRIVATE rehab_gateway GTest::gtest_main rehab_warnings)
target_compile_definitions(test_gateway_sources PRIVATE
  GATEWAY_SOURCES_DATA_DIR="${REHAB_SHARED_DIR}/data/emg"
  GATEWAY_SOURCES_WORK_DIR="${CMAKE_CURRENT_BINARY_DIR}/work"
  GATEWAY_SOURCES_DEPLOY_DIR="${CMAKE_SOURCE_DIR}/deploy")
if(TARGET rehab_feature_node)
  target_sources(test_gateway_sources PRIVATE test_feature_node.cpp)
  target_link_libraries(test_gateway_sources PRIVATE rehab_feature_node)
endif()
gtest_discover_tests(test_gateway_sources TEST_PREFIX "gateway_sources." DISCOVERY_TIMEOUT 30)
