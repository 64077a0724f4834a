# The DSP library is in dsp/ (added by the root); this folder holds the DDS node.
add_executable(feature_service src/main.cpp)
target_link_libraries(feature_service PRIVATE rehab_dsp rehab_common rehab_warnings)
