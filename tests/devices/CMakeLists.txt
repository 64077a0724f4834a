# Fake devices of the project's own: each speaks the device side of a real device's protocol on a
# pseudo-terminal, so that the real backends are tested with their protocol stack in the loop.
if(NOT TARGET rehab_sciencemode OR NOT TARGET rehab_dynamixel OR NOT TARGET rehab_gateway)
  return()
endif()
add_library(rehab_fake_devices STATIC src/fake_rehastim2.cpp src/fake_rehamove3.cpp src/fake_stimulator.cpp
                                      src/fake_dynamixel.cpp src/fake_cyton.cpp src/fake_cia402.cpp)
target_include_directories(rehab_fake_devices PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rehab_fake_devices PUBLIC rehab_sciencemode rehab_dynamixel rehab_canopen rehab_gateway PRIVATE rehab_warnings)

add_executable(fake_stimulator fake_stimulator_main.cpp)
target_link_libraries(fake_stimulator PRIVATE rehab_fake_devices rehab_common rehab_serial rehab_warnings)

# Each backend with its fake device in the loop, in a whole deployment (stimulator_test.py).
find_program(REHAB_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
foreach(device rehastim2 rehamove3)
  foreach(part session coordinator bridge error unplug)
    add_test(NAME devices.${device}_${part}
             COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/stimulator_test.py ${CMAKE_BINARY_DIR}/bin
                     ${CMAKE_SOURCE_DIR} --device ${device} --only ${part})
    set_tests_properties(devices.${device}_${part} PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
  endforeach()
endforeach()
