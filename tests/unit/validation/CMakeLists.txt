# Unit tests of the validation harnesses (rehab_validation) and `rehab validate`.
if(NOT TARGET rehab_validation)
  return()  # the validation library is not part of this build
endif()
add_executable(test_validation
  test_rig.cpp
  test_aan_validation.cpp
  test_scenarios.cpp
  test_cli.cpp)
target_link_libraries(test_validation PRIVATE rehab_validation rehab_session_cli GTest::gtest_main
                      rehab_warnings)
target_compile_definitions(test_validation PRIVATE
  VALIDATION_TEST_DEPLOY_SIM="${CMAKE_SOURCE_DIR}/deploy/sim/knee_extension_patient.json"
  VALIDATION_TEST_WORK_DIR="${CMAKE_CURRENT_BINARY_DIR}")
gtest_discover_tests(test_validation TEST_PREFIX "validation." DISCOVERY_TIMEOUT 30)
