#!/usr/bin/env python3
"""The recorder loses nothing while the host is busy and participants come and go.

A 4-repetition session runs with two CPU-bound processes at normal priority beside it (bounded:
killed when the session ends, at most 300 s) and a `rehab monitor` joining and leaving the domain 6
times while it runs (each a new participant that every writer matches). The recording must then
hold every message of every single-writer stream, by sequence number. Before two changes — writer
heartbeats every 100 ms instead of Fast DDS's 3 s (a missed sample is repaired while still in the
writer's history) and the recorder's DDS threads at real-time priority 5 (deploy/*.json) — such a
run lost about 1300 messages here (windows of 100-500 ms of every stream); each change alone brought
it to 0 in the runs made."""
import os
import subprocess
import time

import rehab_it as it

TOPICS = ["rehab/sim/emg", "rehab/emg/frames", "rehab/emg/features", "rehab/pain/estimate", "rehab/robot/joint_state",
          "rehab/robot/command", "rehab/robot/status", "rehab/stim/command", "rehab/stim/status",
          "rehab/session/state", "rehab/sim/robot_drive", "rehab/sim/stim_output"]


def main():
    tmp, dep = it.make_deployment(["voluntary", "relaxed", "voluntary", "weak"])
    domain, bed = it.unique_domain_and_bed(70)
    hogs = [subprocess.Popen(["/usr/bin/python3", "-c", "import time\nend = time.time() + 300\nwhile time.time() < end: pass"])
            for _ in range(2)]
    try:
        launch = subprocess.Popen([it.REHAB, "launch", dep, "--domain", str(domain), "--bed", bed],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        time.sleep(12)  # the session runs
        for _ in range(6):
            subprocess.run([it.REHAB, "monitor", "--domain", str(domain), "--bed", bed, "--duration", "1"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=60)
            time.sleep(0.5)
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
    total = 0
    for topic in TOPICS:
        seqs = sorted({m["sequence_number"] for m in it.export(recording, topic)})
        if not seqs:
            it.fail("no %s in the recording" % topic)
        missing = seqs[-1] - seqs[0] + 1 - len(seqs)
        total += len(seqs)
        if missing:
            lost[topic] = missing
    if lost:
        it.fail("the recording misses messages (by sequence number): %s" % lost)
    print("ok: %d messages of %d streams recorded without a gap, under 2 CPU hogs and 6 participants joining" %
          (total, len(TOPICS)))
    print("PASS")


if __name__ == "__main__":
    main()
