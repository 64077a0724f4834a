# Fake devices of the project's own: each speaks the device side of a real device's protocol on a
# pseudo-terminal, so that the real backends are tested with their protocol stack in the loop.
if(NOT TARGET rehab_sciencemode)
  return()
endif()
add_library(rehab_fake_devices STATIC src/fake_rehastim2.cpp)
target_include_directories(rehab_fake_devices PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rehab_fake_devices PUBLIC rehab_sciencemode PRIVATE rehab_warnings)

add_executable(fake_rehastim2 fake_rehastim2_main.cpp)
target_link_libraries(fake_rehastim2 PRIVATE rehab_fake_devices rehab_common rehab_serial rehab_warnings)

# The backend with its fake device in the loop, in a whole deployment (rehastim2_test.py).
find_program(REHAB_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
foreach(part session coordinator bridge error unplug)
  add_test(NAME devices.rehastim2_${part}
           COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/rehastim2_test.py ${CMAKE_BINARY_DIR}/bin
                   ${CMAKE_SOURCE_DIR} --only ${part})
  set_tests_properties(devices.rehastim2_${part} PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
endforeach()
