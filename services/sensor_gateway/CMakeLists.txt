add_library(rehab_gateway STATIC src/gateway.cpp)
target_include_directories(rehab_gateway PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rehab_gateway PUBLIC rehab_config PRIVATE rehab_warnings)

add_executable(sensor_gateway src/main.cpp)
target_link_libraries(sensor_gateway PRIVATE rehab_gateway rehab_common rehab_warnings)
