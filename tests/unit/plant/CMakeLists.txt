# Unit tests of the plant simulator (rehab_plant) in virtual time, and one closed-loop session that
# composes the same libraries the DDS nodes run (plant, robot and stimulator bridge cores, EMG
# filter + trigger, session) at their real rates.
if(NOT TARGET rehab_plant)
  return()  # the plant simulator is not part of this build
endif()
add_executable(test_plant test_plant.cpp)
target_link_libraries(test_plant PRIVATE rehab_plant GTest::gtest_main rehab_warnings)
target_compile_definitions(test_plant PRIVATE PLANT_TEST_DEPLOY_DIR="${CMAKE_SOURCE_DIR}/deploy")
gtest_discover_tests(test_plant TEST_PREFIX "plant." DISCOVERY_TIMEOUT 30)

if(TARGET rehab_session_commands AND TARGET rehab_dsp AND TARGET rehab_robot AND TARGET rehab_stim)
  add_executable(test_plant_closed_loop test_closed_loop.cpp)
  target_link_libraries(test_plant_closed_loop PRIVATE rehab_plant rehab_session_commands rehab_dsp rehab_robot
                        rehab_stim GTest::gtest_main rehab_warnings)
  target_compile_definitions(test_plant_closed_loop PRIVATE
    PLANT_TEST_DEPLOY_DIR="${CMAKE_SOURCE_DIR}/deploy"
    PLANT_TEST_SESSION_FILE="${CMAKE_SOURCE_DIR}/tests/integration/short_session.json")
  gtest_discover_tests(test_plant_closed_loop TEST_PREFIX "plant." DISCOVERY_TIMEOUT 30)
endif()
