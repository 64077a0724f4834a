#!/usr/bin/env python3
"""A crashed coordinator, restarted by the launcher, continues its session from its checkpoint.

A calibrated session of 3 voluntary repetitions runs under `rehab launch` (the coordinator's restart
policy on-failure). Once repetition 2 is completed the coordinator is crashed (SIGABRT); the bridges'
own fail-safe at that moment is the fault matrix's subject (aan_coordinator × crash). Asserted:
- the restarted coordinator continues the session of this launch from its checkpoint: it waits paused
  (no repetition, no calibration) until the therapist's `rehab session resume`;
- after the resume the session runs repetition 3 only and finishes; the recording then holds the
  outcomes of repetitions 1-3, each once, all completed; the calibration was not run again and the
  FES ceiling stayed the calibrated amplitude;
- the checkpoint file says the session is no longer in progress, and a new launch of the same bed
  starts a new session instead of continuing it.
"""
import json
import os
import re
import signal
import subprocess
import threading
import time

import rehab_it as it

REPETITIONS = 3


def session_file(folder):
    s = json.load(open(os.path.join(it.HERE, "short_session.json")))
    s["repetitions"] = REPETITIONS
    s["calibration"] = {"enabled": True, "rest_s": 3.0, "fes_amplitude_start_ma": 20.0,
                        "fes_amplitude_step_ma": 6.0, "fes_tolerance_ma": 36.0, "fes_attempt_timeout_s": 6.0}
    path = os.path.join(folder, "session.json")
    json.dump(s, open(path, "w"), indent=1)
    return path


class Launch:
    def __init__(self, dep_file, domain, bed):
        self.proc = subprocess.Popen([it.REHAB, "launch", dep_file, "--domain", str(domain), "--bed", bed],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     start_new_session=True)
        self.lines, self.pids = [], {}
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        for line in self.proc.stdout:
            with self.lock:
                self.lines.append(line.rstrip("\n"))
                m = re.search(r"started (\S+) \(pid (\d+)\)", line)
                if m:
                    self.pids[m.group(1)] = int(m.group(2))

    def wait_for(self, needle, timeout_s, after=0):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            with self.lock:
                for i in range(after, len(self.lines)):
                    if re.search(needle, self.lines[i]):
                        return i
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        return None

    def tail(self, n=40):
        with self.lock:
            return "\n".join(self.lines[-n:])

    def stop(self):
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
        try:
            self.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        self.thread.join(5)
        return "\n".join(self.lines)


def run(attempt):
    tmp, dep_file = it.make_deployment(["voluntary"] * REPETITIONS, tag="ckpt")
    coord_file = os.path.join(tmp, "coordinator.json")
    coord = json.load(open(coord_file))
    coord["session"] = session_file(tmp)
    json.dump(coord, open(coord_file, "w"))
    dep = json.load(open(dep_file))
    for s in dep["hosts"][0]["services"]:
        if s["name"] == "aan_coordinator":
            s["restart"], s["max_restarts"] = "on-failure", 1
    json.dump(dep, open(dep_file, "w"), indent=1)
    domain, bed = it.unique_domain_and_bed(40 + 10 * attempt)
    launch = Launch(dep_file, domain, bed)
    try:
        if launch.wait_for(r"repetition 2 completed", 150) is None:
            return None, "repetition 2 was not completed:\n" + launch.tail(), tmp
        # The coordinator tells of a repetition's end only once its checkpoint is written; 0.3 s later
        # (three heartbeat periods of its writers) its last samples have reached every reader.
        time.sleep(0.3)
        crash_at = len(launch.lines)
        os.kill(launch.pids["aan_coordinator"], signal.SIGABRT)
        restored = launch.wait_for(r"continuing the session of checkpoint", 30, crash_at)
        if restored is None:
            return None, "the restarted coordinator did not continue the session:\n" + launch.tail(), tmp
        print("ok: " + launch.lines[restored].split("info ")[-1].split("warning ")[-1])
        # Paused, and nothing runs, until the therapist resumes.
        time.sleep(3.0)
        with launch.lock:
            after = launch.lines[restored:]
        started = [l for l in after if "repetition_started" in l or "calibration before" in l]
        if started:
            return None, "the restored session ran before the resume: %s" % started, tmp
        # As a therapist would: resume, and once more if it was refused because a service had not
        # reported yet (the restarted coordinator is discovering its peers) or no answer came.
        for _ in range(3):
            out = subprocess.run([it.REHAB, "session", "resume", "--domain", str(domain), "--bed", bed],
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=60)
            print("rehab session resume (exit %d): %s" % (out.returncode, out.stdout.strip()))
            if out.returncode == 0:
                break
            time.sleep(2.0)
        else:
            return None, "the resume was not accepted:\n" + launch.tail(), tmp
        if launch.wait_for(r"repetition_started: repetition 3 of", 20, restored) is None:
            return None, "repetition 3 did not start after the resume:\n" + launch.tail(), tmp
        if launch.wait_for(r"session finished", 90, restored) is None:
            return None, "the session did not finish after the resume:\n" + launch.tail(), tmp
        launch.proc.wait(timeout=60)
        text = launch.stop()
        return (launch.proc.returncode, text, restored), None, tmp
    finally:
        open(os.path.join(tmp, "launch.log"), "w").write(launch.stop() + "\n")


def main():
    for attempt in range(1, 4):
        result, error, tmp = run(attempt)
        if result is None:
            recs = [os.path.join(tmp, f) for f in os.listdir(tmp) if f.endswith(".mcap")]
            stall = max((it.host_stall_ms(r) for r in recs), default=0.0)
            if stall >= it.STALL_MS and attempt < 3:
                print("note: run %d failed during a host stall (loop period %.0f ms): %s; running again" %
                      (attempt, stall, error.splitlines()[0]))
                continue
            it.fail(error + "\n(launcher output: %s)" % os.path.join(tmp, "launch.log"))
        break
    rc, text, restored = result
    if rc != 0:
        it.fail("the launcher exited %d:\n%s" % (rc, text[-3000:]))
    recording = it.recording_path(text)
    # Outcomes: 1 and 2 from the first coordinator, 3 from the restarted one; each once, completed.
    outcomes = it.export(recording, "rehab/session/outcome")
    reps = sorted(o["repetition"] for o in outcomes)
    if reps != list(range(1, REPETITIONS + 1)):
        it.fail("recorded outcomes of repetitions %s, expected 1-%d each once" % (reps, REPETITIONS))
    incomplete = [o["repetition"] for o in outcomes if o["completion_time_s"] < 0]
    if incomplete:
        it.fail("repetitions %s not completed" % incomplete)
    print("ok: outcomes of repetitions %s recorded once each, all completed" % reps)
    # One calibration, kept: no second rest segment; the record published again by the restarted
    # coordinator with the same amplitude; the stimulator's FES never above it.
    requests = it.export(recording, "rehab/calibration/rest_request")
    if len(requests) != 1:
        it.fail("%d rest segments announced; the restarted coordinator must not calibrate again" % len(requests))
    records = [c for c in it.export(recording, "rehab/session/calibration") if c["status"] == "CALIBRATION_SUCCEEDED"]
    amplitudes = {c["fes_amplitude_ma"] for c in records}
    if len(records) < 2 or len(amplitudes) != 1:
        it.fail("succeeded calibration records %s: expected the first and the restored one, same amplitude" %
                [(c["calibration"], c["fes_amplitude_ma"]) for c in records])
    amplitude = amplitudes.pop()
    fes = [ch["amplitude"] for s in it.export(recording, "rehab/stim/status") if s["mode"] == "STIM_FES"
           for ch in s["outputs"]]
    if not fes or max(fes) > amplitude + 1e-9:
        it.fail("stimulator FES outputs up to %s mA; the calibrated amplitude is %.1f mA" %
                (max(fes) if fes else None, amplitude))
    print("ok: one calibration (FES %.1f mA), restored without recalibrating; stimulator FES <= %.1f mA" %
          (amplitude, amplitude))
    # The checkpoint: finished, so a new launch of the bed starts a new session.
    folder = os.path.dirname(recording)
    bed = re.search(r"bed (\S+), domain", text).group(1)
    ck = json.load(open(os.path.join(folder, bed + ".checkpoint.json")))
    if ck["in_progress"] or ck["completed"] != REPETITIONS:
        it.fail("checkpoint after the session: in_progress %s, completed %s" % (ck["in_progress"], ck["completed"]))
    print("ok: checkpoint says %d of %d completed, not in progress" % (ck["completed"], ck["repetitions_total"]))
    # A checkpoint of another launch, in progress, is not continued without --resume.
    ck["in_progress"], ck["completed"] = True, 1
    json.dump(ck, open(os.path.join(folder, bed + ".checkpoint.json"), "w"))
    coord_file = os.path.join(folder, "coordinator.json")
    for env_id, flags, expected in (("another-launch", [], "of an earlier launch"),
                                    ("another-launch", ["--resume"], "continuing the session of checkpoint")):
        proc = subprocess.Popen([os.path.join(it.BIN, "aan_coordinator"), "--config", coord_file, "--bed", bed,
                                 "--domain", str(it.unique_domain_and_bed(90)[0])] + flags,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                env=dict(os.environ, REHAB_LAUNCH_ID=env_id))
        seen = []
        deadline = time.monotonic() + 20
        for line in proc.stdout:
            seen.append(line.rstrip("\n"))
            if expected in line or time.monotonic() > deadline or "running:" in line:
                break
        proc.send_signal(signal.SIGINT)
        rest = proc.communicate(timeout=30)[0]
        if not any(expected in l for l in seen):
            it.fail("coordinator %s with a checkpoint of another launch: expected '%s' in:\n%s" %
                    (" ".join(flags), expected, "\n".join(seen) + rest))
        print("ok: a checkpoint of another launch%s: %s" % (" with --resume" if flags else "", expected))
    print("PASS")


if __name__ == "__main__":
    main()
