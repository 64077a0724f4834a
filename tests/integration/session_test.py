#!/usr/bin/env python3
"""Integration test: the single-host deployment on a DDS domain of its own runs a short AAN
session with a scripted simulated patient; asserts the session completed, that every service
published (message counts in the recording), and that each repetition ended in the support level
its script provokes."""
import json
import os
import re
import subprocess
import sys
import tempfile

BIN = os.path.abspath(sys.argv[1])
SRC = os.path.abspath(sys.argv[2])
DEPLOY = os.path.join(SRC, "deploy")
HERE = os.path.join(SRC, "tests", "integration")
SCRIPT = ["voluntary", "trigger_then_relax", "relaxed", "weak"]
EXPECTED = {"voluntary": "Vol", "trigger_then_relax": "FES Trig", "relaxed": "FES Auto", "weak": "FES & Mech"}


def fail(msg):
    print("FAIL: " + msg)
    sys.exit(1)


def main():
    tmp = tempfile.mkdtemp(prefix="rehab-it-")
    domain = 100 + os.getpid() % 100
    bed = "it%d" % os.getpid()
    sim = json.load(open(os.path.join(DEPLOY, "sim/knee_extension_patient.json")))
    sim["script"] = SCRIPT
    json.dump(sim, open(os.path.join(tmp, "sim.json"), "w"))
    coord = json.load(open(os.path.join(DEPLOY, "coordinator/main.json")))
    coord["session"] = os.path.join(HERE, "short_session.json")
    json.dump(coord, open(os.path.join(tmp, "coordinator.json"), "w"))
    rec = json.load(open(os.path.join(DEPLOY, "recorder/all_topics.json")))
    rec["output_dir"] = tmp
    rec["metadata_files"] = [os.path.join(HERE, "short_session.json")]
    json.dump(rec, open(os.path.join(tmp, "recorder.json"), "w"))
    dep = json.load(open(os.path.join(DEPLOY, "single_host.json")))
    for s in dep["hosts"][0]["services"]:
        s["config"] = os.path.join(DEPLOY, s["config"])
        if s["name"] == "plant_simulator":
            s["config"] = os.path.join(tmp, "sim.json")
        if s["name"] == "aan_coordinator":
            s["config"] = os.path.join(tmp, "coordinator.json")
        if s["name"] == "session_recorder":
            s["config"] = os.path.join(tmp, "recorder.json")
    dep_file = os.path.join(tmp, "deployment.json")
    json.dump(dep, open(dep_file, "w"), indent=1)

    shm_before = set(os.listdir("/dev/shm"))
    proc = subprocess.run([os.path.join(BIN, "rehab"), "launch", dep_file, "--domain", str(domain), "--bed", bed],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=240)
    out = proc.stdout
    open(os.path.join(tmp, "launch.log"), "w").write(out)
    print("\n".join(out.splitlines()[-20:]))
    if proc.returncode != 0:
        fail("rehab launch exited with %d (log: %s)" % (proc.returncode, os.path.join(tmp, "launch.log")))
    if "session finished" not in out:
        fail("the session did not finish")
    m = re.search(r"Session recording: (\S+)", out)
    if not m:
        fail("no recording path printed")
    recording = m.group(1)

    # Every service published: the recording holds each one's topics.
    info = subprocess.run([os.path.join(BIN, "rehab"), "record", "info", recording],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if info.returncode != 0:
        fail("rehab record info failed: " + info.stdout + info.stderr)
    counts = {m.group(1): int(m.group(2))
              for m in re.finditer(r"^\s+\[\d+\] (\S+)\s+(\d+) msgs", info.stdout, re.M)}
    by_service = {
        "plant_simulator": "rehab/sim/emg", "sensor_gateway": "rehab/emg/frames",
        "feature_service": "rehab/emg/features", "fuzzy_inference": "rehab/pain/estimate",
        "aan_coordinator": "rehab/session/state", "robot_bridge": "rehab/robot/joint_state",
        "stimulator_bridge": "rehab/stim/status",
    }
    for service, topic in by_service.items():
        if counts.get(topic, 0) == 0:
            fail("%s published nothing on %s" % (service, topic))
        print("ok: %-18s %-26s %d messages" % (service, topic, counts[topic]))
    beats = subprocess.run([os.path.join(BIN, "rehab"), "export", recording, "--topic", "rehab/health/heartbeat",
                            "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    services = {r["message"]["service"] for r in json.loads(beats.stdout)}
    for s in list(by_service) + ["session_recorder"]:
        if s not in services:
            fail("no heartbeat from %s in the recording" % s)

    # Per-repetition final states match the script.
    exp = subprocess.run([os.path.join(BIN, "rehab"), "export", recording, "--topic", "rehab/session/outcome",
                          "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    outcomes = [r["message"] for r in json.loads(exp.stdout)]
    finals = {o["repetition"]: o["final_state"] for o in outcomes}
    names = {"AAN_VOL": "Vol", "AAN_FES_TRIG": "FES Trig", "AAN_FES_AUTO": "FES Auto", "AAN_FES_MECH": "FES & Mech"}
    for i, behaviour in enumerate(SCRIPT, start=1):
        got = names.get(str(finals.get(i)), str(finals.get(i)))
        if got != EXPECTED[behaviour]:
            fail("repetition %d (%s): final state %s, expected %s" % (i, behaviour, got, EXPECTED[behaviour]))
        print("ok: repetition %d %-18s -> %s" % (i, behaviour, got))

    left = set(os.listdir("/dev/shm")) - shm_before
    if left:
        fail("shared-memory files left behind: %s" % sorted(left))
    print("PASS")


if __name__ == "__main__":
    main()
