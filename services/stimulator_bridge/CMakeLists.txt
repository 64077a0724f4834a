add_library(rehab_stim STATIC src/stim_bridge.cpp)
target_include_directories(rehab_stim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rehab_stim PUBLIC rehab_config rehab_idl PRIVATE rehab_warnings)

add_executable(stimulator_bridge src/main.cpp src/stimulator.cpp)
target_link_libraries(stimulator_bridge PRIVATE rehab_stim rehab_common rehab_warnings)
