#!/usr/bin/env python3
"""Emergency stop from anywhere: during FES, `rehab estop` (a separate process, as a therapist
station would be) engages the latched emergency stop. Measured from the E-stop sample's own source
timestamp to the bridges' first safe status (stimulator every channel 0 and disarmed; robot SAFE and
disarmed). Then: every status stays safe while latched, the session reports the emergency stop,
and after `rehab estop --reset` the bridges stay disarmed (nobody armed them again).
usage: estop_test.py --bin DIR --src DIR [--runs N] [--bound-ms MS]"""
import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

import bridge_failsafe_test as ft


def recorded_estops(args, tmp):
    """The E-stop samples of the session's recording (in `tmp`), as the observer logs them."""
    out = []
    for name in sorted(os.listdir(tmp)):
        if not name.endswith(".mcap"):
            continue
        p = subprocess.run([os.path.join(args.bin, "rehab"), "export", os.path.join(tmp, name), "--topic",
                            "rehab/safety/estop", "--json", "--quiet"], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
        if p.returncode == 0:
            out += [{"src_ns": r["message"]["source_timestamp_ns"], "engaged": r["message"]["engaged"]}
                    for r in json.loads(p.stdout)]
    return out


def run_once(args, run):
    tmp = tempfile.mkdtemp(prefix="rehab-estop-")
    dep_file = ft.make_deployment(args.src, tmp, 1.0)
    domain, bed = ft.domain_and_bed(run + 40)
    observer, obs_file = ft.start_observer(args, tmp, dep_file, domain, bed)
    log = ft.ObserverLog(obs_file)
    launch = ft.Launch(args, tmp, dep_file, domain, bed)
    rehab = os.path.join(args.bin, "rehab")
    r = {"run": run}
    try:
        ft.wait_until(lambda: (log.poll(), ft.fes_on(log))[1], 90, "FES on with the robot armed", launch)
        p = subprocess.run([rehab, "estop", "--bed", bed, "--domain", str(domain), "--reason", "test"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=30)
        if p.returncode != 0:
            raise ft.TestFailure("rehab estop failed: " + p.stdout)
        print("run %d: %s" % (run, (p.stdout.strip().splitlines() or [""])[-1]))
        time.sleep(2.0)
        subprocess.run([rehab, "estop", "--reset", "--bed", bed, "--domain", str(domain)],
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=30)
        time.sleep(1.5)
        log.poll()
    finally:
        launch.stop()
        observer.send_signal(signal.SIGTERM)
        observer.wait(timeout=15)
    log.poll()
    stops = log.of("estop")
    if not any(e["engaged"] for e in stops):
        # `rehab estop` waits for the bed's own E-stop readers (the bridges, the coordinator, the
        # recorder) before it writes and leaves, not for this test's observer: on a loaded host the
        # observer's secure handshake with it can still be under way. The recorder's copy says when.
        stops = recorded_estops(args, tmp)
        print("run %d: the observer had not matched `rehab estop`'s writer; the E-stop's times are the "
              "recording's (%d samples)" % (run, len(stops)))
    engaged = [e for e in stops if e["engaged"]]
    resets = [e for e in stops if not e["engaged"]]
    if not engaged:
        raise ft.TestFailure("neither the observer nor the recording has the emergency stop")
    t0 = engaged[0]["src_ns"]
    t_reset = resets[0]["src_ns"] if resets else None
    stim = sorted(log.of("stim_status"), key=lambda s: s["src_ns"])
    robot = sorted(log.of("robot_status"), key=lambda s: s["src_ns"])
    s0 = ft.first([s for s in stim if s["src_ns"] >= t0], lambda s: max(s["outputs"] or [0]) == 0 and not s["armed"])
    r0 = ft.first([s for s in robot if s["src_ns"] >= t0], lambda s: s["mode"] == "ROBOT_SAFE" and not s["armed"])
    if s0 is None or r0 is None:
        raise ft.TestFailure("an actuator never reached its safe state after the emergency stop")
    r["stim_zero_ms"] = ft.ms(t0, s0["src_ns"])
    r["robot_safe_ms"] = ft.ms(t0, r0["src_ns"])
    after_s = [s for s in stim if s["src_ns"] > s0["src_ns"]]
    after_r = [s for s in robot if s["src_ns"] > r0["src_ns"]]
    r["unsafe_after"] = sum(1 for s in after_s if max(s["outputs"] or [0]) > 0 or s["armed"]) + \
        sum(1 for s in after_r if s["armed"] or s["mode"] not in ft.SAFE_ROBOT_MODES)
    r["latched_span_s"] = ((t_reset or t0) - t0) / 1e9
    r["statuses_after_reset"] = len([s for s in stim if t_reset and s["src_ns"] > t_reset])
    failures = []
    for key in ("stim_zero_ms", "robot_safe_ms"):
        if r[key] > args.bound_ms:
            failures.append("%s %.1f ms (bound %.0f ms)" % (key, r[key], args.bound_ms))
    if r["unsafe_after"]:
        failures.append("%d statuses armed or active after the safe state (latched, then reset)" % r["unsafe_after"])
    if t_reset is None:
        failures.append("the reset was never seen")
    elif r["statuses_after_reset"] == 0:
        failures.append("no stimulator status after the reset: nothing shows the bridges stayed disarmed")
    if "emergency" not in "\n".join(launch.all_lines()):
        failures.append("the session never reported the emergency stop")
    r["failures"] = failures
    return r


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--bin", required=True)
    p.add_argument("--src", required=True)
    p.add_argument("--runs", type=int, default=2)
    p.add_argument("--bound-ms", type=float, default=50.0, help="safety bound (issue 7: 50 ms)")
    args = p.parse_args()
    args.fault = "estop"
    args.bin, args.src = os.path.abspath(args.bin), os.path.abspath(args.src)
    results = [run_once(args, i) for i in range(args.runs)]
    print("run  stimulator at 0 (ms)  robot SAFE (ms)  unsafe after  latched (s)")
    for r in results:
        print("%3d  %20.1f  %15.1f  %12d  %11.2f" % (r["run"], r["stim_zero_ms"], r["robot_safe_ms"],
                                                   r["unsafe_after"], r["latched_span_s"]))
    worst = max(r["stim_zero_ms"] for r in results), max(r["robot_safe_ms"] for r in results)
    print("worst: stimulator %.1f ms, robot %.1f ms (bound %.0f ms)" % (worst[0], worst[1], args.bound_ms))
    failed = [f for r in results for f in r["failures"]]
    for f in failed:
        print("FAIL: " + f)
    print("%d passed, %d failed" % (len(results) - len({r["run"] for r in results if r["failures"]}),
                                    len({r["run"] for r in results if r["failures"]})))
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
