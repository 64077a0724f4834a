cmake_minimum_required(VERSION 3.25)
project(hybrid_rehab VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(REHAB_WERROR "Treat warnings as errors in project code" ON)
# The fault-injection hook (--fault-hook, common/include/rehab/common/fault_hook.hpp) exists only
# for the fault tests: a clinical build configures -DREHAB_FAULT_INJECTION=OFF, and then no
# service offers --fault-hook (it is an unknown flag) and the fault tests are not built.
option(REHAB_FAULT_INJECTION "Build the fault-injection hook the fault tests use" ON)
set(REHAB_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH
    "Folder holding the shared test data (data/emg, data/fis)")

find_package(fastcdr REQUIRED)
find_package(fastrtps REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(spdlog REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(GTest REQUIRED)
find_package(Threads REQUIRED)
find_package(OpenSSL REQUIRED)

# Warning flags for project targets (not for generated type support).
add_library(rehab_warnings INTERFACE)
target_compile_options(rehab_warnings INTERFACE -Wall -Wextra -Wpedantic)
if(REHAB_WERROR)
  target_compile_options(rehab_warnings INTERFACE -Werror)
endif()

# Long fuzzing runs (tests/fuzz/README.md): every target built for libFuzzer, with ASan and UBSan.
option(REHAB_FUZZ "Instrument every target for libFuzzer with ASan and UBSan (clang only)" OFF)
if(REHAB_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "REHAB_FUZZ needs clang: -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

enable_testing()
include(GoogleTest)

# Subdirectories are added only when present so each area can be built on its own.
set(REHAB_SUBDIRS
    idl
    common
    services/plant_simulator
    services/feature_service/dsp
    services/fuzzy_inference/engine
    services/aan_coordinator/session
    services/aan_coordinator/validation
    services/session_recorder/mcap
    services/sensor_gateway
    services/feature_service
    services/fuzzy_inference
    services/aan_coordinator
    services/robot_bridge
    services/stimulator_bridge
    services/session_recorder
    services/console
    tools/rehab
    tools/remote_relay
    tests
    bench)
# REHAB_ONLY (a ;-list of the folders above) builds a subset, e.g. one library and its tests.
set(REHAB_ONLY "" CACHE STRING "Build only these subdirectories (empty: all)")
if(REHAB_ONLY)
  set(REHAB_SUBDIRS ${REHAB_ONLY})
endif()
foreach(dir IN LISTS REHAB_SUBDIRS)
  if(EXISTS ${CMAKE_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
