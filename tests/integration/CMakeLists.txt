# Multi-process tests over real DDS: each run takes a DDS domain and bed of its own.
find_program(REHAB_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
add_test(NAME integration.single_host_session
         COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/session_test.py
                 ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR})
foreach(mode bad-config ctrl-c two-sessions no-pain)
  add_test(NAME integration.launch_${mode}
           COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/launch_test.py
                   ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR} ${mode})
endforeach()
add_test(NAME integration.calibration_session
         COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/calibration_test.py
                 ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR})
set_tests_properties(integration.calibration_session PROPERTIES TIMEOUT 900 RUN_SERIAL TRUE)
set_tests_properties(integration.single_host_session integration.launch_ctrl-c
                     integration.launch_two-sessions integration.launch_no-pain PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)

# Every executable answers --help (exit 0, a usage line) and refuses an unknown flag (exit 2).
foreach(exe rehab plant_simulator sensor_gateway feature_service fuzzy_inference aan_coordinator
            robot_bridge stimulator_bridge session_recorder remote_relay)
  # Both: exit status 0 and a usage line (PASS_REGULAR_EXPRESSION alone would ignore the status).
  add_test(NAME integration.help_${exe}
           COMMAND sh -c "out=$(\"$0\" --help) || { echo \"--help exited with $?\"; exit 1; }; case \"$out\" in *'usage: '*) echo ok ;; *) echo \"no usage line in: $out\"; exit 1 ;; esac"
                   ${CMAKE_BINARY_DIR}/bin/${exe})
  add_test(NAME integration.unknown_flag_${exe}
           COMMAND sh -c "\"$0\" --no-such-flag; test $? -eq 2" ${CMAKE_BINARY_DIR}/bin/${exe})
endforeach()

# Every service refuses a --cpus naming a CPU this host lacks (exit 2, the option named), before any
# DDS participant exists.
foreach(pair plant_simulator:sim/knee_extension_patient.json robot_bridge:robot/lower_limb.json
             stimulator_bridge:stim/current_controlled.json sensor_gateway:gateway/simulated_1khz.json
             feature_service:features/emg_1khz.json fuzzy_inference:fuzzy/pain_model.json
             session_recorder:recorder/all_topics.json aan_coordinator:coordinator/main.json)
  string(REPLACE ":" ";" parts "${pair}")
  list(GET parts 0 exe)
  list(GET parts 1 cfg)
  add_test(NAME integration.bad_cpus_${exe}
           COMMAND sh -c "out=$(\"$0\" --config \"$1\" --cpus 4095 --domain 231 2>&1); rc=$?; echo \"$out\"; test $rc -eq 2 && echo \"$out\" | grep -q \"cpus: '4095': CPU 4095 does not exist\""
                   ${CMAKE_BINARY_DIR}/bin/${exe} ${CMAKE_SOURCE_DIR}/deploy/${cfg})
endforeach()

# Every service and every command-line tool refuses a bed id with a wildcard or a path (exit 2, the
# option named): a writer in partition "bed:*" reaches every bed, and a bed id names files.
foreach(pair plant_simulator:sim/knee_extension_patient.json robot_bridge:robot/lower_limb.json
             stimulator_bridge:stim/current_controlled.json sensor_gateway:gateway/simulated_1khz.json
             feature_service:features/emg_1khz.json fuzzy_inference:fuzzy/pain_model.json
             session_recorder:recorder/all_topics.json aan_coordinator:coordinator/main.json)
  string(REPLACE ":" ";" parts "${pair}")
  list(GET parts 0 exe)
  list(GET parts 1 cfg)
  foreach(bad "*" "../../x")
    string(MAKE_C_IDENTIFIER "${bad}" bad_name)
    add_test(NAME integration.bad_bed_${exe}_${bad_name}
             COMMAND sh -c "out=$(\"$0\" --config \"$1\" --bed \"$2\" --check-config 2>&1); rc=$?; echo \"$out\"; test $rc -eq 2 && echo \"$out\" | grep -q -- \"--bed: '$2'\""
                     ${CMAKE_BINARY_DIR}/bin/${exe} ${CMAKE_SOURCE_DIR}/deploy/${cfg} "${bad}")
  endforeach()
endforeach()
foreach(tool "session:pause" "estop:" "monitor:--duration=1" "launch:${CMAKE_SOURCE_DIR}/deploy/single_host.json")
  string(REPLACE ":" ";" parts "${tool}")
  list(GET parts 0 cmd)
  list(LENGTH parts n)
  set(arg "")
  if(n GREATER 1)
    list(GET parts 1 arg)
  endif()
  foreach(bad "*" "../../x")
    string(MAKE_C_IDENTIFIER "${bad}" bad_name)
    add_test(NAME integration.bad_bed_rehab_${cmd}_${bad_name}
             COMMAND sh -c "out=$(\"$0\" $1 $2 --bed \"$3\" 2>&1); rc=$?; echo \"$out\"; test $rc -eq 2 && echo \"$out\" | grep -q -- \"--bed: '$3'\""
                     ${CMAKE_BINARY_DIR}/bin/rehab ${cmd} "${arg}" "${bad}")
  endforeach()
endforeach()

# A crashed coordinator, restarted by the launcher, continues its session from its checkpoint.
add_test(NAME integration.coordinator_restart_checkpoint
         COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/checkpoint_test.py
                 ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR})
set_tests_properties(integration.coordinator_restart_checkpoint PROPERTIES TIMEOUT 900 RUN_SERIAL TRUE)

# A service frozen longer than its participant lease asks to be restarted (--restart-after-freeze).
add_test(NAME integration.restart_after_freeze
         COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/freeze_restart_test.py
                 ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR})
set_tests_properties(integration.restart_after_freeze PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)

# Nothing lost by the recorder while the host is busy and participants join and leave.
add_test(NAME integration.recorder_no_loss_under_load
         COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/recorder_load_test.py
                 ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR})
set_tests_properties(integration.recorder_no_loss_under_load PROPERTIES TIMEOUT 400 RUN_SERIAL TRUE)

add_test(NAME integration.recorder_kill_recover
         COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/recorder_kill_test.py
                 ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR})
set_tests_properties(integration.recorder_kill_recover PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)

# Every message of a real session's recording is stamped and sequenced; the report's latency
# figures come out of it (not timed).
add_test(NAME integration.timestamps_and_latency_report
         COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/timestamps_test.py
                 ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR})
set_tests_properties(integration.timestamps_and_latency_report PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
