add_library(rehab_stim STATIC src/stim_bridge.cpp)
target_include_directories(rehab_stim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rehab_stim PUBLIC rehab_config rehab_idl PRIVATE rehab_warnings)

# rehab_sciencemode: the Hasomed ScienceMode protocols, codec and PC-side state machine. Pure.
add_library(rehab_sciencemode STATIC sciencemode/src/sm2.cpp sciencemode/src/rehastim2_master.cpp
            sciencemode/src/sm4.cpp sciencemode/src/rehamove3_master.cpp)
target_include_directories(rehab_sciencemode PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/sciencemode/include)
target_link_libraries(rehab_sciencemode PUBLIC rehab_serial PRIVATE rehab_warnings)

# rehab_stim_backends: the Stimulator backends (simulated; RehaStim 2 on a serial port).
add_library(rehab_stim_backends STATIC src/stimulator.cpp src/serial_stimulator.cpp)
target_link_libraries(rehab_stim_backends PUBLIC rehab_stim rehab_common rehab_sciencemode rehab_serial
                      PRIVATE rehab_warnings)

add_executable(stimulator_bridge src/main.cpp)
target_link_libraries(stimulator_bridge PRIVATE rehab_stim_backends rehab_warnings)
