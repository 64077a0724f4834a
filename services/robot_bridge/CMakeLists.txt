add_library(rehab_robot STATIC src/robot_bridge.cpp)
target_include_directories(rehab_robot PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rehab_robot PUBLIC rehab_config rehab_idl PRIVATE rehab_warnings)

add_executable(robot_bridge src/main.cpp src/robot_device.cpp)
target_link_libraries(robot_bridge PRIVATE rehab_robot rehab_common rehab_warnings)
