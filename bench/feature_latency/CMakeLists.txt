# bench_feature_latency: the feature service's latency over real DDS in one process (FeatureNode
# between a frame writer and a features reader), beside a trivial echo over the same hops.
if(TARGET rehab_feature_node AND TARGET rehab_common)
  add_executable(bench_feature_latency bench_feature_latency.cpp)
  target_link_libraries(bench_feature_latency PRIVATE rehab_feature_node rehab_common rehab_warnings)
  target_compile_definitions(bench_feature_latency PRIVATE
    FEATURE_LATENCY_DEFAULT_CONFIG="${CMAKE_SOURCE_DIR}/deploy/features/emg_1khz.json")
  # A short smoke run: the pipeline works end to end and every window comes back (not a timing test).
  add_test(NAME gateway_sources.bench_feature_latency_smoke
           COMMAND bench_feature_latency --frames 300 --warmup 50
                   --json ${CMAKE_CURRENT_BINARY_DIR}/feature_latency_smoke.json)
  set_tests_properties(gateway_sources.bench_feature_latency_smoke PROPERTIES TIMEOUT 60)
endif()
