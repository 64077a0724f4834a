#!/usr/bin/env python3
"""The recorder loses nothing while the host is busy and participants come and go.

A 6-repetition session runs with two CPU-bound processes at normal priority beside it (bounded:
killed when the session ends, at most 300 s) and a `rehab monitor` joining and leaving the domain 6
times while it runs (each a new participant that every writer matches). The recording must then
hold every message of every single-writer stream, by sequence number. Before two changes — writer
heartbeats every 100 ms instead of Fast DDS's 3 s (a missed sample is repaired while still in the
writer's history) and the recorder's DDS threads at real-time priority 5 (deploy/*.json) — such a
run lost about 1300 messages here (windows of 100-500 ms of every stream); each change alone brought
it to 0 in the runs made.

A CI run then still lost 1-3 messages of each depth-1 status stream (and of the depth-4 joint
state): their writers had overwritten a missed sample before the repair came. Each join is
therefore followed by a 300 ms pause of the recorder (SIGSTOP/SIGCONT; the recorder is not a
service the watchdog requires, and 300 ms is well inside its 1 s participant lease): the recorder
falls behind every writer at once, as on a loaded host, so every missed sample must be repaired
from its writer's history. That makes the loss reproducible: with each writer keeping only its
contract's depth, such a run lost 7-22 messages of each of the joint state, the robot and
stimulator statuses and commands, and the simulated drive and output stage. The writers of
volatile streams now keep at least 64 samples (common/src/dds.cpp), and the same run lost nothing
here. Commands are the exception: their 100 ms lifespan removes a command from its writer, so one the
paused recorder missed cannot be repaired (a CI run lost 2 of about 1100 stimulation commands); with
pauses longer than the lifespan their losses are printed, not asserted (without pauses, asserted like
the rest).

Optional arguments after BIN SRC: the number of CPU hogs, of monitor joins and the recorder's pause
in ms (default 2, 6 and 300; 0: no pause), for a heavier run by hand."""
import os
import signal
import subprocess
import sys
import time

import rehab_it as it

TOPICS = ["rehab/sim/emg", "rehab/emg/frames", "rehab/emg/features", "rehab/pain/estimate", "rehab/robot/joint_state",
          "rehab/robot/command", "rehab/robot/status", "rehab/stim/command", "rehab/stim/status",
          "rehab/session/state", "rehab/sim/robot_drive", "rehab/sim/stim_output"]
COMMAND_TOPICS = {"rehab/robot/command", "rehab/stim/command"}


def recorder_pid(launch_pid):
    """The session recorder the launcher started (its child)."""
    out = subprocess.run(["pgrep", "-P", str(launch_pid), "-f", "session_recorder"], capture_output=True,
                         text=True).stdout.split()
    if len(out) != 1:
        it.fail("expected one session_recorder child of the launcher, found %r" % out)
    return int(out[0])


def main():
    hog_count = int(sys.argv[3]) if len(sys.argv) > 3 else 2
    join_count = int(sys.argv[4]) if len(sys.argv) > 4 else 6
    pause_ms = int(sys.argv[5]) if len(sys.argv) > 5 else 300
    # Six repetitions: long enough for the joins and pauses below on a loaded host (with four, a CI
    # run's session finished, and its recorder exited, before the last pause).
    tmp, dep = it.make_deployment(["voluntary", "relaxed", "voluntary", "weak", "voluntary", "relaxed"])
    domain, bed = it.unique_domain_and_bed(70)
    hogs = [subprocess.Popen(["/usr/bin/python3", "-c", "import time\nend = time.time() + 300\nwhile time.time() < end: pass"])
            for _ in range(hog_count)]
    try:
        launch = subprocess.Popen([it.REHAB, "launch", dep, "--domain", str(domain), "--bed", bed],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        time.sleep(12)  # the session runs
        recorder = recorder_pid(launch.pid)
        pauses = 0
        for _ in range(join_count):
            subprocess.run([it.REHAB, "monitor", "--domain", str(domain), "--bed", bed, "--duration", "1"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=60)
            if launch.poll() is not None:
                break  # the session ended (its recorder with it): what was recorded is checked below
            if pause_ms > 0:
                try:
                    os.kill(recorder, signal.SIGSTOP)
                except ProcessLookupError:
                    break  # the recorder finished between the check and the pause
                try:
                    time.sleep(pause_ms / 1000.0)
                finally:
                    try:
                        os.kill(recorder, signal.SIGCONT)
                    except ProcessLookupError:
                        pass
                pauses += 1
            time.sleep(0.5)
        if pause_ms > 0 and pauses < join_count:
            print("note: the session ended after %d of %d recorder pauses" % (pauses, join_count))
        out = launch.communicate(timeout=300)[0]
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    open(os.path.join(tmp, "launch.log"), "w").write(out)
    if launch.returncode != 0 or "session finished" not in out:
        it.fail("the session did not finish (exit %d; log %s)" % (launch.returncode, os.path.join(tmp, "launch.log")))
    recording = it.recording_path(out)
    lost = {}
    commands_lost = {}
    total = 0
    for topic in TOPICS:
        seqs = sorted({m["sequence_number"] for m in it.export(recording, topic)})
        if not seqs:
            it.fail("no %s in the recording" % topic)
        missing = seqs[-1] - seqs[0] + 1 - len(seqs)
        total += len(seqs)
        if missing:
            # A command's 100 ms lifespan removes it from its writer: a recorder paused longer than
            # that cannot have a command it missed repaired (a CI run lost 2 stimulation commands
            # over six 300 ms pauses). Reported; asserted only in a run without pauses.
            if topic in COMMAND_TOPICS and pause_ms > 100:
                commands_lost[topic] = missing
            else:
                lost[topic] = missing
    if commands_lost:
        print("note: commands missed during the recorder's pauses (past their 100 ms lifespan): %s" % commands_lost)
    if lost:
        it.fail("the recording misses messages (by sequence number): %s" % lost)
    print("ok: %d messages of %d streams recorded without a gap, under %d CPU hogs, %d participants joining "
          "and the recorder paused %d times for %d ms" % (total, len(TOPICS), hog_count, join_count,
                                                      pauses, pause_ms))
    print("PASS")


if __name__ == "__main__":
    main()
