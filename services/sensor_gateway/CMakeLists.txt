# rehab_gateway: the pure gateway logic (checks and framing, EMG sources that need no DDS such as
# the recorded-file replay, the health verdict); sensor_gateway: the DDS node.
add_library(rehab_gateway STATIC src/gateway.cpp src/file_source.cpp src/health.cpp src/cyton.cpp)
target_include_directories(rehab_gateway PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# rehab_dsp for its TextRowParser: one parser for `rehab dsp` and the replay.
target_link_libraries(rehab_gateway PUBLIC rehab_config rehab_dsp rehab_serial PRIVATE rehab_warnings)

add_executable(sensor_gateway src/main.cpp)
target_link_libraries(sensor_gateway PRIVATE rehab_gateway rehab_common rehab_warnings)
