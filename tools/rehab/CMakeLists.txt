# The `rehab` command-line tool: one binary, one subcommand per area.
# Each area contributes a library exposing `int cli_main(int argc, char** argv)`; it is linked in
# when its target exists, so the tool builds with any subset of the project.
if(TARGET rehab_common)
  add_library(rehab_system_cli STATIC system/system_cli.cpp system/deployment.cpp
                                      system/supervisor.cpp system/watcher.cpp system/pairs.cpp
                                      security/pki.cpp security/security_cli.cpp)
  target_link_libraries(rehab_system_cli PUBLIC rehab_common PRIVATE OpenSSL::Crypto rehab_warnings)
  if(TARGET rehab_mcap)
    target_sources(rehab_system_cli PRIVATE system/replay.cpp)
    target_link_libraries(rehab_system_cli PRIVATE rehab_mcap)
    target_compile_definitions(rehab_system_cli PUBLIC REHAB_HAVE_REPLAY)
  endif()
  add_library(rehab_bench_cli STATIC bench/bench_latency.cpp)
  target_link_libraries(rehab_bench_cli PUBLIC rehab_common PRIVATE rehab_warnings)
  target_compile_definitions(rehab_bench_cli PRIVATE
    REHAB_BENCH_DEFAULT_DEPLOYMENT="${CMAKE_SOURCE_DIR}/deploy/single_host.json")
endif()

add_executable(rehab main.cpp)
target_link_libraries(rehab PRIVATE rehab_warnings)
set(_rehab_cli_areas
    "rehab_dsp_cli:REHAB_HAVE_DSP_CLI"
    "rehab_fuzzy_cli:REHAB_HAVE_FUZZY_CLI"
    "rehab_mcap_cli:REHAB_HAVE_MCAP_CLI"
    "rehab_session_cli:REHAB_HAVE_SESSION_CLI"
    "rehab_system_cli:REHAB_HAVE_SYSTEM_CLI"
    "rehab_bench_cli:REHAB_HAVE_BENCH_CLI")
foreach(entry IN LISTS _rehab_cli_areas)
  string(REPLACE ":" ";" parts "${entry}")
  list(GET parts 0 tgt)
  list(GET parts 1 def)
  if(TARGET ${tgt})
    target_link_libraries(rehab PRIVATE ${tgt})
    target_compile_definitions(rehab PRIVATE ${def})
  endif()
endforeach()
