# The DSP library is in dsp/ (added by the root). This folder holds the node: rehab_feature_node,
# the frame processing as a class without DDS (shared by the node and bench/feature_latency), and
# the feature_service executable that connects it to DDS.
add_library(rehab_feature_node STATIC src/feature_node.cpp)
target_include_directories(rehab_feature_node PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rehab_feature_node PUBLIC rehab_dsp rehab_config rehab_idl spdlog::spdlog
                      PRIVATE rehab_warnings)

add_executable(feature_service src/main.cpp)
target_link_libraries(feature_service PRIVATE rehab_feature_node rehab_common rehab_warnings)
