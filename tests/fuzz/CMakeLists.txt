# libFuzzer target for the .fis parser (and what a parsed system must then survive: validation,
# evaluation, writing and reading back). libFuzzer needs clang; under other compilers this
# folder adds nothing. Build and run (see services/fuzzy_inference/engine/README.md):
#   cmake -S /work/main -B build-fuzz -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
#         -DREHAB_ONLY="services/fuzzy_inference/engine;tests/fuzz"
#   cmake --build build-fuzz -j2 --target fuzz_fis_parser
#   mkdir -p /tmp/fis_corpus   # new inputs go to the first folder, keep it out of the tree
#   build-fuzz/bin/fuzz_fis_parser -max_total_time=300 -max_len=4096 -dict=tests/fuzz/fis.dict \
#         /tmp/fis_corpus tests/fuzz/corpus/fis deploy/fis ../shared/data/fis
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(STATUS "tests/fuzz: compiler is ${CMAKE_CXX_COMPILER_ID}, libFuzzer targets need clang")
  return()
endif()
if(NOT TARGET rehab_fuzzy)
  message(STATUS "tests/fuzz: rehab_fuzzy is not part of this build, no .fis fuzzer")
  return()
endif()

# The engine's sources are compiled into the fuzzer so that they are instrumented too.
get_target_property(_fuzzy_sources rehab_fuzzy SOURCES)
get_target_property(_fuzzy_dir rehab_fuzzy SOURCE_DIR)
list(TRANSFORM _fuzzy_sources PREPEND "${_fuzzy_dir}/")
add_executable(fuzz_fis_parser fuzz_fis_parser.cpp ${_fuzzy_sources})
target_include_directories(fuzz_fis_parser PRIVATE ${_fuzzy_dir}/include)
target_link_libraries(fuzz_fis_parser PRIVATE Eigen3::Eigen nlohmann_json::nlohmann_json
                      rehab_warnings)
target_compile_options(fuzz_fis_parser PRIVATE -fsanitize=fuzzer,address,undefined
                       -fno-sanitize-recover=undefined)
target_link_options(fuzz_fis_parser PRIVATE -fsanitize=fuzzer,address,undefined)

# A short smoke run in ctest (seconds); the multi-minute run is the command above. libFuzzer
# writes new inputs into the first corpus folder, so that one is in the build tree.
set(_fis_scratch_corpus ${CMAKE_CURRENT_BINARY_DIR}/fis_corpus)
file(MAKE_DIRECTORY ${_fis_scratch_corpus})
add_test(NAME fuzzy.fuzz_fis_parser_smoke
         COMMAND fuzz_fis_parser -runs=3000 -seed=1 -max_len=4096
                 -dict=${CMAKE_CURRENT_SOURCE_DIR}/fis.dict ${_fis_scratch_corpus}
                 ${CMAKE_CURRENT_SOURCE_DIR}/corpus/fis ${CMAKE_SOURCE_DIR}/deploy/fis
                 ${REHAB_SHARED_DIR}/data/fis)
set_tests_properties(fuzzy.fuzz_fis_parser_smoke PROPERTIES TIMEOUT 120)
