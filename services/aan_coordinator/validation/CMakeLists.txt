# rehab_validation: the protocol validation harnesses in virtual time (the plant simulator, EMG
# chain, robot bridge core and session composed in one loop); rehab_session_cli: `rehab validate`.

# Some of these folders are added after this one (the robot bridge, and dsp in some subsets), so
# their presence in the build's folder list is checked rather than their targets.
foreach(_needed idl services/plant_simulator services/feature_service/dsp services/robot_bridge
                services/aan_coordinator/session)
  if(NOT _needed IN_LIST REHAB_SUBDIRS OR NOT EXISTS ${CMAKE_SOURCE_DIR}/${_needed}/CMakeLists.txt)
    message(STATUS "rehab_validation skipped: ${_needed} is not part of this build")
    return()
  endif()
endforeach()

add_library(rehab_validation STATIC
  src/rig.cpp
  src/exercise_models.cpp
  src/aan_validation.cpp
  src/clinical.cpp
  src/oscs.cpp)
target_include_directories(rehab_validation PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rehab_validation
  PUBLIC rehab_session_commands rehab_plant rehab_dsp rehab_robot nlohmann_json::nlohmann_json
  PRIVATE rehab_warnings)

add_library(rehab_session_cli STATIC src/cli.cpp)
target_link_libraries(rehab_session_cli PUBLIC rehab_validation rehab_config PRIVATE rehab_warnings)
