add_library(rehab_robot STATIC src/robot_bridge.cpp)
target_include_directories(rehab_robot PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rehab_robot PUBLIC rehab_config rehab_idl PRIVATE rehab_warnings)

# rehab_dynamixel: Dynamixel Protocol 2.0 and the servo bus master (pure).
add_library(rehab_dynamixel STATIC dynamixel/src/protocol2.cpp dynamixel/src/servo_master.cpp)
target_include_directories(rehab_dynamixel PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/dynamixel/include)
target_link_libraries(rehab_dynamixel PUBLIC rehab_robot rehab_serial PRIVATE rehab_warnings)

# rehab_canopen: CAN links (SocketCAN, a fake bus) and a minimal CiA 402 master (pure).
add_library(rehab_canopen STATIC canopen/src/can.cpp canopen/src/cia402_master.cpp)
target_include_directories(rehab_canopen PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/canopen/include)
target_link_libraries(rehab_canopen PUBLIC rehab_robot Threads::Threads PRIVATE rehab_warnings)

# rehab_robot_backends: the RobotDevice backends (simulated; Dynamixel servos on a serial port).
add_library(rehab_robot_backends STATIC src/robot_device.cpp src/dynamixel_robot.cpp src/cia402_robot.cpp)
target_link_libraries(rehab_robot_backends PUBLIC rehab_robot rehab_dynamixel rehab_canopen rehab_common rehab_serial
                      PRIVATE rehab_warnings)

add_executable(robot_bridge src/main.cpp)
target_link_libraries(robot_bridge PRIVATE rehab_robot_backends rehab_warnings)
