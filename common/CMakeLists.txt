# rehab_config: strict JSON configuration and command-line parsing (no DDS).
add_library(rehab_config STATIC src/config.cpp src/cli.cpp)
target_include_directories(rehab_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rehab_config PUBLIC nlohmann_json::nlohmann_json PRIVATE rehab_warnings)

# rehab_serial: serial ports for the device backends and pseudo-terminals for their fake devices.
add_library(rehab_serial STATIC src/serial_port.cpp src/serial_link.cpp)
target_include_directories(rehab_serial PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rehab_serial PUBLIC Threads::Threads PRIVATE rehab_warnings util)

# rehab_common: the DDS runtime (participant, topic contracts, typed writers/readers) and what every
# service process shares (logging, signals, loop timing, heartbeat).
if(TARGET rehab_idl)
  add_library(rehab_common STATIC src/topics.cpp src/dds.cpp src/node.cpp src/fault_hook.cpp src/access.cpp
                                   src/security.cpp)
  target_include_directories(rehab_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(rehab_common PUBLIC rehab_config rehab_idl spdlog::spdlog Threads::Threads
                        PRIVATE OpenSSL::Crypto rehab_warnings)
  target_compile_definitions(rehab_common PRIVATE REHAB_FAULT_INJECTION=$<BOOL:${REHAB_FAULT_INJECTION}>)
endif()
