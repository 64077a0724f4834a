# Unit tests of the EMG signal-processing library (rehab_dsp) and `rehab dsp`.
# SciPy references are generated at test time by scipy_reference.py with Debian's python3.
set(DSP_TEST_PYTHON "/usr/bin/python3" CACHE FILEPATH "Python with SciPy for the dsp references")

add_executable(test_dsp
  test_filter.cpp
  test_features.cpp
  test_trigger.cpp
  test_frame_check.cpp
  test_cli.cpp)
target_link_libraries(test_dsp PRIVATE rehab_dsp GTest::gtest_main rehab_warnings)
target_compile_definitions(test_dsp PRIVATE
  DSP_TEST_DATA_DIR="${REHAB_SHARED_DIR}/data/emg"
  DSP_TEST_WORK_DIR="${CMAKE_CURRENT_BINARY_DIR}"
  DSP_TEST_SCRIPT_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
  DSP_TEST_PYTHON="${DSP_TEST_PYTHON}")

# The rehab tool may be added after this folder; decide at the end of configuration.
function(_dsp_test_link_rehab)
  if(TARGET rehab)
    target_compile_definitions(test_dsp PRIVATE DSP_TEST_REHAB="$<TARGET_FILE:rehab>")
    add_dependencies(test_dsp rehab)
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${CMAKE_SOURCE_DIR} CALL _dsp_test_link_rehab)

gtest_discover_tests(test_dsp TEST_PREFIX "dsp." DISCOVERY_TIMEOUT 30)
