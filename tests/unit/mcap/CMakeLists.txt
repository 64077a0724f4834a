# Tests of the MCAP recording library: round trips, crash safety, truncation, queue losses,
# IDL/CDR decoding, the CLI, and an independent reader (npm @mcap/core + omgidl-serialization).
add_library(mcap_test_support STATIC test_messages.cpp crash_safety.cpp)
target_include_directories(mcap_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mcap_test_support PUBLIC rehab_mcap fastcdr PRIVATE rehab_warnings)

add_executable(test_mcap
    writer_reader_test.cpp
    truncation_test.cpp
    crash_test.cpp
    recording_queue_test.cpp
    idl_cdr_test.cpp
    hostile_test.cpp
    cli_test.cpp)
target_link_libraries(test_mcap PRIVATE mcap_test_support rehab_mcap_cli GTest::gtest_main
                                        rehab_warnings)
target_compile_definitions(test_mcap PRIVATE MCAP_TEST_HOSTILE_DIR="${REHAB_SHARED_DIR}/data/hostile/mcap")
# `rehab replay` is tested on crafted recordings too; the tool may be added after this folder.
function(_mcap_test_link_rehab)
  if(TARGET rehab)
    target_compile_definitions(test_mcap PRIVATE MCAP_TEST_REHAB="$<TARGET_FILE:rehab>")
    add_dependencies(test_mcap rehab)
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${CMAKE_SOURCE_DIR} CALL _mcap_test_link_rehab)
gtest_discover_tests(test_mcap TEST_PREFIX "mcap." DISCOVERY_TIMEOUT 60)

# Writes the recordings the independent reader checks, including one from a recorder process
# killed with SIGKILL and then recovered.
add_executable(mcap_js_fixture js_fixture.cpp)
target_link_libraries(mcap_js_fixture PRIVATE mcap_test_support rehab_warnings)
set(_fixture_dir ${CMAKE_CURRENT_BINARY_DIR}/js_fixture)
add_test(NAME mcap_js_fixture COMMAND mcap_js_fixture ${_fixture_dir})
set_tests_properties(mcap_js_fixture PROPERTIES FIXTURES_SETUP mcap_js_files TIMEOUT 60)

find_program(REHAB_NODE node REQUIRED)
add_test(NAME mcap_independent_reader
         COMMAND ${REHAB_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/js/verify.mjs ${_fixture_dir}/expected.json)
set_tests_properties(mcap_independent_reader PROPERTIES FIXTURES_REQUIRED mcap_js_files TIMEOUT 120)

# Benchmark: a separate command, not a ctest test (prints figures, never fails on time).
add_executable(mcap_bench_recording bench_recording.cpp)
target_link_libraries(mcap_bench_recording PRIVATE mcap_test_support rehab_warnings)
