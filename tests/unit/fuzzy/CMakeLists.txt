# Unit tests of the fuzzy engine, the pain model and `rehab fis` (test names start with "fuzzy").
find_library(REHAB_FUZZYLITE_LIBRARY fuzzylite)
find_path(REHAB_FUZZYLITE_INCLUDE fl/Headers.h)

add_executable(test_fuzzy
    test_membership.cpp
    test_fis_io.cpp
    test_engine.cpp
    test_pain_model.cpp
    test_cli.cpp)
target_link_libraries(test_fuzzy PRIVATE rehab_fuzzy GTest::gtest_main rehab_warnings)
target_compile_definitions(test_fuzzy PRIVATE
    REHAB_SHARED_DATA="${REHAB_SHARED_DIR}/data"
    REHAB_DEPLOY_FIS="${CMAKE_SOURCE_DIR}/deploy/fis")
if(REHAB_FUZZYLITE_LIBRARY AND REHAB_FUZZYLITE_INCLUDE)
  target_sources(test_fuzzy PRIVATE test_fuzzylite_agreement.cpp)
  target_include_directories(test_fuzzy SYSTEM PRIVATE ${REHAB_FUZZYLITE_INCLUDE})
  target_link_libraries(test_fuzzy PRIVATE ${REHAB_FUZZYLITE_LIBRARY})
else()
  message(WARNING "fuzzylite (Debian libfuzzylite-dev) not found: the agreement test is left out")
endif()

# The CLI tests run the `rehab` executable, which may be defined after this folder: decide once
# every folder has been added.
function(rehab_fuzzy_link_cli_tests)
  if(TARGET rehab)
    target_compile_definitions(test_fuzzy PRIVATE REHAB_EXE="$<TARGET_FILE:rehab>")
    add_dependencies(test_fuzzy rehab)
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${CMAKE_SOURCE_DIR} CALL rehab_fuzzy_link_cli_tests)

gtest_discover_tests(test_fuzzy TEST_PREFIX "fuzzy." DISCOVERY_TIMEOUT 60)
