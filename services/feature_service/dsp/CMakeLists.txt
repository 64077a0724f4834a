# rehab_dsp: the pure EMG signal-processing library of the feature service (no DDS, no threads,
# no clock), and rehab_dsp_cli: `rehab dsp` on offline text data.
add_library(rehab_dsp STATIC
  src/butterworth.cpp
  src/sos_filter.cpp
  src/frame_check.cpp
  src/features.cpp
  src/normalise.cpp
  src/trigger.cpp
  src/text_input.cpp)
target_include_directories(rehab_dsp PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(rehab_dsp PUBLIC cxx_std_17)
target_link_libraries(rehab_dsp PRIVATE rehab_warnings)

add_library(rehab_dsp_cli STATIC src/cli.cpp)
target_link_libraries(rehab_dsp_cli PUBLIC rehab_dsp PRIVATE rehab_warnings)
