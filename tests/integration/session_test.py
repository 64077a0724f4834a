#!/usr/bin/env python3
"""Integration test: the single-host deployment on a DDS domain of its own runs a short AAN
session with a scripted simulated patient; asserts the session completed, that every service
published (message counts and heartbeats in the recording), that each repetition ended in the
support level its script provokes, and that no shared-memory file was left behind."""
import os
import subprocess

import rehab_it as it

SCRIPT = ["voluntary", "trigger_then_relax", "relaxed", "weak"]


def main():
    tmp, dep_file = it.make_deployment(SCRIPT)
    domain, bed = it.unique_domain_and_bed()
    shm_before = it.shm_files()
    proc = subprocess.run([it.REHAB, "launch", dep_file, "--domain", str(domain), "--bed", bed],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=240)
    out = proc.stdout
    open(os.path.join(tmp, "launch.log"), "w").write(out)
    print("\n".join(out.splitlines()[-12:]))
    if proc.returncode != 0:
        it.fail("rehab launch exited with %d (log: %s)" % (proc.returncode, os.path.join(tmp, "launch.log")))
    if "session finished" not in out:
        it.fail("the session did not finish")
    recording = it.recording_path(out)
    if not recording:
        it.fail("no recording path printed")
    # No reader of any service refused a sample for a resource limit (each heartbeat counts them as
    # lost and the service logs it): a depth-1 reader whose max_samples left no room for the changes
    # it knew it missed refused samples at every session start.
    refused = [l for l in out.splitlines() if "refused by a reader's resource limits" in l]
    if refused:
        it.fail("samples refused by readers' resource limits:\n" + "\n".join(refused))
    print("ok: no sample refused by a reader's resource limits")

    counts = it.channel_counts(recording)
    by_service = {
        "plant_simulator": "rehab/sim/emg", "sensor_gateway": "rehab/emg/frames",
        "feature_service": "rehab/emg/features", "fuzzy_inference": "rehab/pain/estimate",
        "aan_coordinator": "rehab/session/state", "robot_bridge": "rehab/robot/joint_state",
        "stimulator_bridge": "rehab/stim/status",
    }
    for service, topic in by_service.items():
        if counts.get(topic, 0) == 0:
            it.fail("%s published nothing on %s" % (service, topic))
        print("ok: %-18s %-26s %d messages" % (service, topic, counts[topic]))
    services = {m["service"] for m in it.export(recording, "rehab/health/heartbeat")}
    for s in list(by_service) + ["session_recorder"]:
        if s not in services:
            it.fail("no heartbeat from %s in the recording" % s)
    it.check_final_states(recording, SCRIPT)
    print("ok: " + it.independent_reader(recording, bed, tmp))
    left = it.shm_left_behind(shm_before)
    if left:
        it.fail("shared-memory files left behind: %s" % sorted(left))
    print("PASS")


if __name__ == "__main__":
    main()
