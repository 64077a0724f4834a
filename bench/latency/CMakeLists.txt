# bench_raw_pingpong: the raw Fast DDS baseline of `rehab bench latency` (plain DDS API, opaque
# payloads of our messages' sizes, two processes).
find_package(fastrtps REQUIRED)
add_executable(bench_raw_pingpong raw_pingpong.cpp)
target_link_libraries(bench_raw_pingpong PRIVATE fastrtps fastcdr rehab_common rehab_warnings)
target_compile_definitions(bench_raw_pingpong PRIVATE
  RAW_PINGPONG_DEFAULT_PROFILES="${CMAKE_SOURCE_DIR}/deploy/dds/profiles.xml")
add_test(NAME bench.raw_pingpong_smoke
         COMMAND bench_raw_pingpong --samples 50 --warmup 10
                 --json ${CMAKE_CURRENT_BINARY_DIR}/raw_pingpong_smoke.json)
set_tests_properties(bench.raw_pingpong_smoke PROPERTIES TIMEOUT 120)

# `rehab bench latency` as a short smoke run: the whole system starts, and every figure (baseline,
# each hop, both end-to-end paths) comes out (exit 1 if one is missing). Never time-bounded.
if(TARGET rehab)
  add_test(NAME bench.latency_smoke
           COMMAND rehab bench latency --samples 40 --baseline-samples 50 --estops 5
                   --session ${CMAKE_SOURCE_DIR}/tests/integration/short_session.json
                   --json ${CMAKE_CURRENT_BINARY_DIR}/latency_smoke.json)
  # The deployment runs with DDS Security: an identity store of the build's, created on the first run.
  set_tests_properties(bench.latency_smoke PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE
                       ENVIRONMENT REHAB_SECURITY_DIR=${CMAKE_BINARY_DIR}/test-security)
endif()

# The raw chain (--chain: a timer-driven source and relays in processes of their own) runs end to
# end (every chain arrives: exit 0), and a malformed chain is refused before anything starts.
add_test(NAME bench.raw_chain_smoke
         COMMAND bench_raw_pingpong --topics pain:232:8 --samples 10 --warmup 2 --fanout 1
                 --chain src:64:8:8:5000,mid:64:8:8:5000,end:64:1:1:20000 --chains 20
                 --json ${CMAKE_CURRENT_BINARY_DIR}/raw_chain_smoke.json)
set_tests_properties(bench.raw_chain_smoke PROPERTIES TIMEOUT 120)  # exit 1 if a chain was lost
add_test(NAME bench.raw_chain_refuses_bad_periods
         COMMAND sh -c "out=$(\"$0\" --chain a:64:1:1:5000,b:64:1:1:7000 2>&1); rc=$?; echo \"$out\"; test $rc -eq 2 && echo \"$out\" | grep -q \"chain: 'b': every stage needs\""
                 $<TARGET_FILE:bench_raw_pingpong>)
