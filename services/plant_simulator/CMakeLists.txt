add_library(rehab_plant STATIC src/plant.cpp)
target_include_directories(rehab_plant PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rehab_plant PUBLIC rehab_config PRIVATE rehab_warnings)

if(TARGET rehab_common)
  add_executable(plant_simulator src/main.cpp)
  target_link_libraries(plant_simulator PRIVATE rehab_plant rehab_common rehab_warnings)
endif()
