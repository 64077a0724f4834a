# Each area's tests live in their own folder; a folder is added when it has a CMakeLists.txt.
file(GLOB _rehab_test_areas LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR}
     ${CMAKE_CURRENT_SOURCE_DIR}/unit/* ${CMAKE_CURRENT_SOURCE_DIR}/integration
     ${CMAKE_CURRENT_SOURCE_DIR}/fault ${CMAKE_CURRENT_SOURCE_DIR}/fuzz ${CMAKE_CURRENT_SOURCE_DIR}/netns
     ${CMAKE_CURRENT_SOURCE_DIR}/security ${CMAKE_CURRENT_SOURCE_DIR}/interop ${CMAKE_CURRENT_SOURCE_DIR}/console
     ${CMAKE_CURRENT_SOURCE_DIR}/devices)
foreach(area IN LISTS _rehab_test_areas)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()

# Every C++ file formatted as .clang-format says (scripts/check-format.sh --fix formats them).
add_test(NAME hygiene.format COMMAND ${CMAKE_SOURCE_DIR}/scripts/check-format.sh)
