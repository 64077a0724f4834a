# Time from a bridge command to the fake device applying it, per device backend.
if(TARGET rehab_fake_devices AND TARGET rehab_stim_backends)
  add_executable(bench_devices bench_devices.cpp)
  target_link_libraries(bench_devices PRIVATE rehab_fake_devices rehab_stim_backends rehab_serial rehab_config
                        rehab_warnings)
endif()
