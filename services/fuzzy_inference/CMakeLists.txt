# The fuzzy engine is in engine/ (added by the root); this folder holds the DDS node.
add_executable(fuzzy_inference src/main.cpp)
target_link_libraries(fuzzy_inference PRIVATE rehab_fuzzy rehab_common rehab_warnings)
