#!/usr/bin/env python3
"""The disk fills during FES: the recorder's folder is a tmpfs of its own, and once FES is on with
the robot armed the test fills it (a file of zeros up to ENOSPC). The recorder can no longer write
and reports a FAULT; the coordinator pauses the session (a safety event about session_recorder);
stimulation is at 0 from then on while paused; the file does not read as a whole recording; the
therapist's resume is accepted (therapy goes on unrecorded), and the coordinator, whose checkpoint
folder (a tmpfs too) was filled at the same moment, then says crash recovery is off.
Measured from the source timestamps: fill -> pause event, pause event -> stimulator at 0.
Needs root (mount); skipped with a message otherwise.
usage: disk_full_test.py --bin DIR --src DIR"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import bridge_failsafe_test as ft


def fill(folder):
    """Writes zeros into folder/filler until the file system says it is full."""
    block = b"\0" * (1 << 20)
    with open(os.path.join(folder, "filler"), "wb", buffering=0) as f:
        try:
            for _ in range(64):  # bounded: the file systems are 32 MiB at most
                f.write(block)
        except OSError:
            pass


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--bin", required=True)
    p.add_argument("--src", required=True)
    args = p.parse_args()
    args.bin, args.src = os.path.abspath(args.bin), os.path.abspath(args.src)
    if os.geteuid() != 0:
        print("SKIP: mounting a tmpfs needs root")
        return 0
    tmp = tempfile.mkdtemp(prefix="rehab-diskfull-")
    disk = os.path.join(tmp, "disk")  # the recorder's
    ckpt = os.path.join(tmp, "ckpt")  # the coordinator's checkpoint
    for folder, size in ((disk, "32m"), (ckpt, "1m")):
        os.mkdir(folder)
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=" + size, "tmpfs", folder], stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True)
        if r.returncode != 0:
            subprocess.run(["umount", "-l", disk], stderr=subprocess.DEVNULL)
            print("SKIP: cannot mount a tmpfs here: " + r.stdout.strip())
            return 0
    failures = []
    try:
        dep_file = ft.make_deployment(args.src, tmp, 1.0)
        rec_file = os.path.join(tmp, "recorder.json")
        rec = json.load(open(rec_file))
        rec["output_dir"] = disk
        json.dump(rec, open(rec_file, "w"))
        coord_file = os.path.join(tmp, "coordinator.json")
        coord = json.load(open(coord_file))
        coord["checkpoint_dir"] = ckpt
        json.dump(coord, open(coord_file, "w"))
        domain, bed = ft.domain_and_bed(50)
        observer, obs_file = ft.start_observer(args, tmp, dep_file, domain, bed)
        log = ft.ObserverLog(obs_file)
        launch = ft.Launch(args, tmp, dep_file, domain, bed)
        try:
            ft.wait_until(lambda: (log.poll(), ft.fes_on(log))[1], 90, "FES on with the robot armed", launch)
            t_fill = time.time_ns()
            fill(ckpt)  # the checkpoint's folder first: the next checkpoint (the pause's) fails
            fill(disk)
            pause_events = lambda: [e for e in log.of("safety")
                                    if e["subject"] == "session_recorder" and e["source"] == "aan_coordinator"]
            ft.wait_until(lambda: (log.poll(), bool(pause_events()))[1], 30,
                          "the coordinator's safety event about the recording", launch)
            time.sleep(2.0)  # paused: everything must stay off
            log.poll()
            # The therapist has seen it and goes on, unrecorded: accepted (the recorder is not a
            # required service). The next checkpoint (a repetition's end) cannot be written either.
            t_resume = time.time_ns()
            resume = subprocess.run([os.path.join(args.bin, "rehab"), "session", "resume", "--bed", bed, "--domain",
                                     str(domain)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                    timeout=60)
            print("rehab session resume: exit %d: %s" % (resume.returncode, resume.stdout.strip()[-200:]))
            if resume.returncode != 0:
                failures.append("the therapist's resume after the pause was refused")
            ft.wait_until(lambda: launch.saw("crash recovery off"), 40,
                          "the coordinator saying its checkpoint cannot be written", launch)
        finally:
            launch.stop()
            observer.terminate()
            observer.wait(timeout=15)
        log.poll()
        lines = launch.all_lines()
        event = pause_events()[0]
        t0 = event["src_ns"]
        print("ok: safety event from %s about %s: %s" % (event["source"], event["subject"], event["reason"]))
        print("fill -> pause event: %.0f ms" % ((t0 - t_fill) / 1e6))
        if not any("session_recorder" in l and "FAULT cannot write the recording" in l for l in lines):
            failures.append("the launcher never showed the recorder's FAULT")
        recovery = [l for l in lines if "aan_coordinator" in l and "crash recovery off" in l]
        if not recovery:
            failures.append("the coordinator never said that its checkpoint cannot be written")
        else:
            print("ok: " + recovery[0].strip()[:200])
        stim = sorted((s for s in log.of("stim_status") if s["src_ns"] < t_resume), key=lambda s: s["src_ns"])
        before = [s for s in stim if s["src_ns"] < t_fill and max(s["outputs"] or [0]) > 0]
        if not before:
            failures.append("no stimulation before the disk filled (the fault did not hit FES)")
        zero = ft.first([s for s in stim if s["src_ns"] >= t0], lambda s: max(s["outputs"] or [0]) == 0)
        if zero is None:
            failures.append("the stimulator never reached 0 after the pause")
        else:
            print("pause event -> stimulator at 0: %.1f ms" % ((zero["src_ns"] - t0) / 1e6))
            after = [s for s in stim if s["src_ns"] > zero["src_ns"]]
            on = [s for s in after if max(s["outputs"] or [0]) > 0]
            if len(after) < 10:
                failures.append("only %d stimulator statuses between the pause and the resume" % len(after))
            if on:
                failures.append("%d stimulator statuses above 0 while paused" % len(on))
            print("ok: %d stimulator statuses between the pause and the resume, every one at 0" % len(after))
        files = [os.path.join(disk, f) for f in os.listdir(disk) if f.endswith(".mcap")]
        if not files:
            failures.append("no recording in the full folder")
        else:
            info = subprocess.run([os.path.join(args.bin, "rehab"), "record", "info", files[0]],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            state = [l for l in info.stdout.splitlines() if l.startswith("state:")]
            print("rehab record info: exit %d, %s" % (info.returncode, state[0] if state else info.stdout[-300:]))
            if "complete (summary and footer valid)" in info.stdout:
                failures.append("the recording of a full disk reads as whole")
    finally:
        subprocess.run(["umount", "-l", disk])
        subprocess.run(["umount", "-l", ckpt])
    for f in failures:
        print("FAIL: " + f)
    print("PASS" if not failures else "FAILED")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
