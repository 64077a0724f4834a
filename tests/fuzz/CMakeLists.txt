# A fuzzer for every parser of untrusted bytes: configuration JSON (with the gateway's loader),
# the .fis text and JSON of the fuzzy engine, EMG text rows, the MCAP reader with its IDL schemas
# and CDR decoding, and the IDL parser with the CDR decoder on arbitrary payloads. Each is a
# libFuzzer entry point. Under clang it is linked with libFuzzer (and ASan/UBSan); under other
# compilers with fuzz_driver.cpp, which runs the corpus and bounded random mutations of it. The
# short runs below are part of ctest; long, coverage-guided runs: tests/fuzz/README.md.
set(_fuzz_clang OFF)
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  set(_fuzz_clang ON)
endif()

# rehab_fuzzer(NAME LIBRARY MAX_LEN [FIXTURE name] CORPUS...)
function(rehab_fuzzer name lib max_len)
  cmake_parse_arguments(F "" "FIXTURE" "" ${ARGN})
  if(NOT TARGET ${lib})
    message(STATUS "tests/fuzz: ${lib} is not part of this build, no ${name}")
    return()
  endif()
  if(_fuzz_clang)
    add_executable(${name} ${name}.cpp)
    target_compile_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
    # libFuzzer writes new inputs into the first corpus folder: one in the build tree.
    set(_scratch ${CMAKE_CURRENT_BINARY_DIR}/${name}_corpus)
    file(MAKE_DIRECTORY ${_scratch})
    set(_args -runs=20000 -seed=1 -max_len=${max_len} -max_total_time=15 -rss_limit_mb=2048 ${_scratch}
              ${F_UNPARSED_ARGUMENTS})
  else()
    add_executable(${name} ${name}.cpp fuzz_driver.cpp)
    set(_args --runs 20000 --seconds 15 --seed 1 --max-len ${max_len} ${F_UNPARSED_ARGUMENTS})
  endif()
  target_link_libraries(${name} PRIVATE ${lib} rehab_warnings)
  add_test(NAME fuzz.${name}_smoke COMMAND ${name} ${_args} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(fuzz.${name}_smoke PROPERTIES TIMEOUT 120)
  if(F_FIXTURE)
    set_tests_properties(fuzz.${name}_smoke PROPERTIES FIXTURES_REQUIRED ${F_FIXTURE})
  endif()
endfunction()

set(_c ${CMAKE_CURRENT_SOURCE_DIR}/corpus)
rehab_fuzzer(fuzz_fis_parser rehab_fuzzy 4096 ${_c}/fis ${CMAKE_SOURCE_DIR}/deploy/fis ${REHAB_SHARED_DIR}/data/fis)
rehab_fuzzer(fuzz_fis_json rehab_fuzzy 8192 ${_c}/fis_json)
rehab_fuzzer(fuzz_config_json rehab_gateway 4096 ${CMAKE_SOURCE_DIR}/deploy)
rehab_fuzzer(fuzz_emg_rows rehab_dsp 4096 ${_c}/emg_rows)
rehab_fuzzer(fuzz_idl_cdr rehab_mcap 4096 ${_c}/idl_cdr)
# ScienceMode 2 and 4 from the serial line: the codecs, the bridge's sides and the fake devices' sides.
rehab_fuzzer(fuzz_sciencemode rehab_fake_devices 2048 ${_c}/sciencemode)
# Dynamixel Protocol 2.0 from the bus: the codec, the servo master and the fake servos.
rehab_fuzzer(fuzz_dynamixel rehab_fake_devices 2048 ${_c}/dynamixel)
# OpenBCI Cyton packets from the dongle: the parser and the link.
rehab_fuzzer(fuzz_cyton rehab_gateway 2048 ${_c}/cyton)
# CAN frames from the bus: the CiA 402 master and the fake drive.
rehab_fuzzer(fuzz_canopen rehab_fake_devices 2048 ${_c}/canopen)
# The recordings written by tests/unit/mcap's fixture (one recovered after SIGKILL) and the crafted
# ones of ../shared/data/hostile.
rehab_fuzzer(fuzz_mcap_reader rehab_mcap 65536 FIXTURE mcap_js_files
             ${CMAKE_BINARY_DIR}/tests/unit/mcap/js_fixture ${REHAB_SHARED_DIR}/data/hostile/mcap)
