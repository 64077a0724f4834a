# Fuzzy engine vs fuzzylite (Debian libfuzzylite-dev), same .fis files and resolution, one run.
# Own timing loop (no Google Benchmark): both engines are timed side by side in one process.
find_library(REHAB_BENCH_FUZZYLITE_LIBRARY fuzzylite)
find_path(REHAB_BENCH_FUZZYLITE_INCLUDE fl/Headers.h)
if(NOT TARGET rehab_fuzzy OR NOT REHAB_BENCH_FUZZYLITE_LIBRARY OR NOT REHAB_BENCH_FUZZYLITE_INCLUDE)
  message(STATUS "bench/fuzzy: needs rehab_fuzzy and fuzzylite (libfuzzylite-dev), not built")
  return()
endif()
add_executable(bench_fuzzy bench_fuzzy.cpp)
target_include_directories(bench_fuzzy SYSTEM PRIVATE ${REHAB_BENCH_FUZZYLITE_INCLUDE})
target_link_libraries(bench_fuzzy PRIVATE rehab_fuzzy ${REHAB_BENCH_FUZZYLITE_LIBRARY}
                      rehab_warnings)
target_compile_definitions(bench_fuzzy PRIVATE
    REHAB_SHARED_DATA="${REHAB_SHARED_DIR}/data"
    REHAB_DEPLOY_FIS="${CMAKE_SOURCE_DIR}/deploy/fis")
