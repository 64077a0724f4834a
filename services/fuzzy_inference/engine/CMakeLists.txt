# Fuzzy inference engine (MATLAB-compatible .fis), the two-block pain model and `rehab fis`.
add_library(rehab_fuzzy STATIC
    src/membership.cpp
    src/fis.cpp
    src/fis_reader.cpp
    src/fis_writer.cpp
    src/engine.cpp
    src/reference.cpp
    src/generate.cpp
    src/pain_model.cpp)
target_include_directories(rehab_fuzzy PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rehab_fuzzy PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
                      PRIVATE rehab_warnings)

add_library(rehab_fuzzy_cli STATIC src/cli.cpp)
target_link_libraries(rehab_fuzzy_cli PUBLIC rehab_fuzzy PRIVATE rehab_warnings)
