# The therapist console (services/console) against live simulated sessions.
find_program(REHAB_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)

# The page in Debian's chromium (headless, playwright-core from tests/console/node_modules): log-in,
# live data, E-stop click -> safe state at the page (p50/p99 over 22 clicks), a pain threshold set
# from the page in the recording's audit trail, an observer without controls whose forged commands
# are refused. Screenshots and logs: build/tests/console/browser_test/.
add_test(NAME console.browser
         COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/browser_test.py
                 ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR})
set_tests_properties(console.browser PROPERTIES TIMEOUT 1200 RUN_SERIAL TRUE)

# The Foxglove WebSocket through Foxglove's own client and OMG IDL decoder: every message of every
# channel decoded for 15 s, 401 without a token, a client's publish refused or ignored.
add_test(NAME console.foxglove
         COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/foxglove_test.py
                 ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR} 15)
# One of two viewers stops reading for 20 s (the first ~10 s fill the kernel's buffers of its
# connection, the rest the console's queue): the console's memory, the other viewer's rate, the
# command streams' deadlines, and the stalled viewer's `dropped` notices (figures printed).
add_test(NAME console.stalled_client
         COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/stall_test.py
                 ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR} 20)
set_tests_properties(console.foxglove console.stalled_client PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
# Root, like tests/netns: the console in a `clinic` network namespace, chromium in a `remote` one
# loading the page 20 times during one session (join times printed against the 3 s target).
add_test(NAME console.remote_join
         COMMAND ${REHAB_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/remote_join_test.py
                 ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR} 20)
set_tests_properties(console.remote_join PROPERTIES TIMEOUT 420 RUN_SERIAL TRUE)
