# The therapist console (docs/console.md): rehab_console (pure: credentials, bounded outboxes, the
# protocol, the clinic overview, EMG display decimation), rehab_console_node (the DDS hub and the
# Boost.Beast server) and the console executable. The page is web/, uPlot in web/node_modules.
find_package(Boost 1.74 REQUIRED)
find_package(OpenSSL REQUIRED)

add_library(rehab_console STATIC src/audit.cpp src/credentials.cpp src/outbox.cpp src/protocol.cpp)
target_include_directories(rehab_console PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rehab_console PUBLIC rehab_idl nlohmann_json::nlohmann_json
                      PRIVATE rehab_config OpenSSL::Crypto rehab_warnings)

add_library(rehab_console_node STATIC src/hub.cpp src/server.cpp)
target_link_libraries(rehab_console_node PUBLIC rehab_console rehab_common rehab_mcap rehab_idl_schemas Boost::boost OpenSSL::SSL
                      OpenSSL::Crypto PRIVATE rehab_warnings)

add_executable(console src/main.cpp)
target_compile_definitions(console PRIVATE REHAB_CONSOLE_WEB_ROOT="${CMAKE_CURRENT_SOURCE_DIR}/web")
target_link_libraries(console PRIVATE rehab_console_node rehab_common rehab_config rehab_warnings)
