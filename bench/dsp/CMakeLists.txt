# bench_dsp: filter + features for 8 channels at 10 kHz as a multiple of real time, beside
# scipy.signal.sosfilt timed on the same data in the same run (Debian's /usr/bin/python3).
find_package(benchmark REQUIRED)
set(DSP_BENCH_PYTHON "/usr/bin/python3" CACHE FILEPATH "Python with SciPy for bench_dsp")
add_executable(bench_dsp bench_dsp.cpp)
target_link_libraries(bench_dsp PRIVATE rehab_dsp benchmark::benchmark rehab_warnings)
target_compile_definitions(bench_dsp PRIVATE
  DSP_BENCH_PYTHON="${DSP_BENCH_PYTHON}"
  DSP_BENCH_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/scipy_sosfilt_bench.py")
