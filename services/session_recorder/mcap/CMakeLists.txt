# MCAP recording library (writer, reader, recovery, IDL-driven CDR decoding) and the
# `rehab record|export|report` command-line entry point.
find_package(PkgConfig REQUIRED)
pkg_check_modules(REHAB_ZSTD REQUIRED IMPORTED_TARGET libzstd)
pkg_check_modules(REHAB_LZ4 REQUIRED IMPORTED_TARGET liblz4)
find_package(ZLIB REQUIRED)

add_library(rehab_mcap STATIC
    src/records.cpp
    src/writer.cpp
    src/reader.cpp
    src/recover.cpp
    src/recording_queue.cpp
    src/idl.cpp
    src/cdr.cpp)
target_include_directories(rehab_mcap PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                      PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(rehab_mcap
    PUBLIC nlohmann_json::nlohmann_json Threads::Threads
    PRIVATE rehab_warnings PkgConfig::REHAB_ZSTD PkgConfig::REHAB_LZ4 ZLIB::ZLIB)

add_library(rehab_mcap_cli STATIC
    cli/cli_main.cpp
    cli/info.cpp
    cli/export.cpp
    cli/report.cpp
    cli/report_latency.cpp)
target_include_directories(rehab_mcap_cli PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cli)
target_link_libraries(rehab_mcap_cli PUBLIC rehab_mcap PRIVATE rehab_config rehab_warnings)
