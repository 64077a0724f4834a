#!/usr/bin/env python3
"""A real stimulator backend with its fake device in the loop (tests/devices/fake_stimulator on a
pseudo-terminal, driving the plant simulator's output stage with what it applies), for the RehaStim 2
(ScienceMode 2) or the RehaMove 3 (ScienceMode 4 mid level):

  session      a whole AAN session runs with ScienceMode 2 between the stimulator bridge and the
               device: every repetition ends in the support level its script provokes, and FES
               current reached the patient through the protocol;
  coordinator  the coordinator killed during FES → the device's output at 0 by the bridge's own
               stop (its 50 ms command deadline), not by the device's watchdog;
  bridge       the bridge killed during FES → the fake device's own watchdog stops it within its
               time (RehaStim 2: 1.2 s without a valid packet; RehaMove 3: 2 s without a poll);
  error        an electrode error during FES (RehaStim 2: its StimulationError frame; RehaMove 3:
               reported in the next Ml_Get_Current_Data answer) → the bridge's safe state and a
               device fault, and the coordinator stops the session;
  unplug       the link unplugged (pty closed) → a device fault within 100 ms; plugged in again →
               the bridge initialises the device anew.

Times are CLOCK_MONOTONIC on this host: the fault's instant in this process, the fake device's
stamps on what it applies, and this process's receipt of the bridge's log line (late by at most
the pipe's delay, so an upper bound).

usage: stimulator_test.py BUILD/bin SOURCE --device rehastim2|rehamove3
       [--only session|coordinator|bridge|error|unplug]
"""
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "integration"))
import rehab_it as it  # noqa: E402  (reads BUILD/bin SOURCE from argv)
import rehab_security  # noqa: E402

ONLY = sys.argv[sys.argv.index("--only") + 1] if "--only" in sys.argv else None
DEVICE = sys.argv[sys.argv.index("--device") + 1] if "--device" in sys.argv else "rehastim2"
if DEVICE not in ("rehastim2", "rehamove3"):
    sys.exit("--device: rehastim2 or rehamove3, not %s" % DEVICE)
KILL_BOUND_MS = 100.0  # the bridges' own fail-safe (tests/fault): the coordinator's loss → safe
# The device's own watchdog: SM2-PDF §2.3 (RehaStim 2); smpt_ml_client.h (RehaMove 3).
WATCHDOG_MS = {"rehastim2": 1200.0, "rehamove3": 2000.0}[DEVICE]
UNPLUG_BOUND_MS = 100.0
# The bridge's line once the device answers: greeted (ScienceMode 2) or initialised (4).
READY = r"device (greeted|initialised)"


class Lines:
    """A process's output, line by line, each stamped with time.monotonic_ns() on receipt."""

    def __init__(self, proc, log_path):
        self.proc, self.lines, self.lock = proc, [], threading.Lock()
        self.log = open(log_path, "w")
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            with self.lock:
                self.lines.append((time.monotonic_ns(), line.rstrip("\n")))
            self.log.write(line)
            self.log.flush()

    def wait(self, pattern, timeout_s, after_ns=0):
        """The first line after `after_ns` matching `pattern`: (receipt ns, match) or None."""
        rx = re.compile(pattern)
        end = time.monotonic() + timeout_s
        while True:
            with self.lock:
                for t, l in self.lines:
                    m = rx.search(l)
                    if t >= after_ns and m:
                        return t, m
            if time.monotonic() >= end:
                return None
            time.sleep(0.005)

    def text(self):
        with self.lock:
            return "\n".join(l for _, l in self.lines)


def applied(fake, after_ns, positive, timeout_s):
    """The fake's first 'applied' line stamped after `after_ns` with current (or with none)."""
    end = time.monotonic() + timeout_s
    rx = re.compile(r"^applied t_ns=(\d+) max_ma=([\d.]+)")
    while time.monotonic() < end:
        with fake.lock:
            for _, l in fake.lines:
                m = rx.match(l)
                if m and int(m.group(1)) >= after_ns and (float(m.group(2)) > 0) == positive:
                    return int(m.group(1)), float(m.group(2))
        time.sleep(0.005)
    return None


def stimulating_now(fake, timeout_s):
    """Waits until what the device applies last has current; False after `timeout_s`."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        with fake.lock:
            last = [l for _, l in fake.lines if l.startswith("applied t_ns=")][-1:]
        if last and float(re.search(r"max_ma=([\d.]+)", last[0]).group(1)) > 0:
            return True
        time.sleep(0.005)
    return False


def setup(tag, script, wait_limit_s=None, restart_bridge=True):
    tmp, dep_file = it.make_deployment(script, tag=tag)
    domain, bed = it.unique_domain_and_bed(hash(tag) % 50)
    link = os.path.join(tmp, DEVICE)
    stim = json.load(open(os.path.join(it.DEPLOY, "stim", "current_controlled.json")))
    stim["backend"] = DEVICE
    stim["device"] = {"port": link}
    json.dump(stim, open(os.path.join(tmp, "stim.json"), "w"))
    if wait_limit_s is not None:
        session = json.load(open(os.path.join(it.HERE, "short_session.json")))
        session["aan"]["wait_limit_s"] = wait_limit_s
        session["repetitions"] = len(script)
        json.dump(session, open(os.path.join(tmp, "session.json"), "w"))
        coord = json.load(open(os.path.join(tmp, "coordinator.json")))
        coord["session"] = os.path.join(tmp, "session.json")
        json.dump(coord, open(os.path.join(tmp, "coordinator.json"), "w"))
    dep = json.load(open(dep_file))
    for s in dep["hosts"][0]["services"]:
        if s["name"] == "stimulator_bridge":
            s["config"] = os.path.join(tmp, "stim.json")
            if not restart_bridge:  # a restarted bridge would stop the device before its watchdog
                s["restart"], s["max_restarts"] = "never", 0
    json.dump(dep, open(dep_file, "w"), indent=1)
    json.dump({"device": DEVICE, "link": link}, open(os.path.join(tmp, "fake.json"), "w"))
    identity = "fake_stimulator." + bed
    store = rehab_security.prepare(it.BIN, dep_file, bed, extra=[identity])
    fake = subprocess.Popen(
        [os.path.join(it.BIN, "fake_stimulator"), "--config", os.path.join(tmp, "fake.json"), "--bed", bed,
         "--domain", str(domain), "--security", store, "--identity", identity, "--control-stdin"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
    fake_lines = Lines(fake, os.path.join(tmp, "fake.log"))
    if not fake_lines.wait(r"pty \S+ linked at", 10):
        it.fail("the fake device did not open its pty (log: %s/fake.log)" % tmp)
    return tmp, dep_file, domain, bed, fake, fake_lines


def launch(tmp, dep_file, domain, bed, name, extra=()):
    proc = subprocess.Popen([it.REHAB, "launch", dep_file, "--domain", str(domain), "--bed", bed] + list(extra),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
                            start_new_session=True)
    return proc, Lines(proc, os.path.join(tmp, name + ".log"))


def pid_of(lines, service):
    got = lines.wait(r"started %s \(pid (\d+)\)" % service, 20)
    if not got:
        it.fail("no pid of %s in the launcher's output" % service)
    return int(got[1].group(1))


def stop(proc, fake):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    if fake.poll() is None:
        fake.terminate()
        try:
            fake.wait(timeout=15)
        except subprocess.TimeoutExpired:
            fake.kill()


def wait_fes(fake, tmp, timeout_s=60):
    on = applied(fake, 0, True, timeout_s)
    if not on:
        it.fail("no FES current reached the fake device (logs: %s)" % tmp)
    return on


def test_session():
    script = ["voluntary", "trigger_then_relax", "relaxed", "weak"]
    tmp, dep_file, domain, bed, fake, fake_lines = setup("-session" + DEVICE, script)
    try:
        proc, out = launch(tmp, dep_file, domain, bed, "launch")
        rc = proc.wait(timeout=240)
        time.sleep(0.2)
        text = out.text()
        if rc != 0 or "session finished" not in text:
            it.fail("the session did not finish (exit %d; log %s/launch.log)" % (rc, tmp))
        recording = it.recording_path(text)
        it.check_final_states(recording, script)
        on = applied(fake_lines, 0, True, 1)
        if not on:
            it.fail("no FES current reached the fake device")
        greeted = [l for l in text.splitlines() if re.search(READY, l)]
        faults = [l for l in text.splitlines() if DEVICE + ": device fault" in l or DEVICE + ": link lost" in l]
        if not greeted:
            it.fail("the bridge never reached the device")
        if faults:
            it.fail("device faults during the session:\n" + "\n".join(faults))
        peak = max(float(m.group(1)) for m in re.finditer(r"max_ma=([\d.]+)", fake_lines.text()))
        print("ok: a whole session with the %s protocol in the loop; FES up to %g mA applied by the "
              "device (%d changes)" % (DEVICE, peak, fake_lines.text().count("applied t_ns=")))
        # What the plant was driven with came from the device, not the bridge.
        stim_writers = it.writers(recording).get("rehab/sim/stim_output", [])
        ids = sorted({w[1] for w in stim_writers})
        if ids != ["fake_stimulator." + bed]:
            it.fail("the plant's output stage was driven by %s, not the fake device alone" % ids)
        print("ok: the plant's output stage driven by the device alone (%s, %d samples)" %
              (ids[0], sum(w[2] for w in stim_writers)))
    finally:
        stop(proc, fake)


def kill_during_fes(tag, service, observe_s, restart_bridge=True):
    """Starts a deployment, SIGKILLs `service` 0.3 s into FES; returns what follows, as
    (ms from the kill to the device at 0, launcher output, fake device's output, kill time)."""
    tmp, dep_file, domain, bed, fake, fake_lines = setup(tag + DEVICE, ["relaxed"] * 4, wait_limit_s=1.0,
                                                         restart_bridge=restart_bridge)
    try:
        proc, out = launch(tmp, dep_file, domain, bed, "launch")
        pid = pid_of(out, service)
        wait_fes(fake_lines, tmp)
        time.sleep(0.3)
        if not stimulating_now(fake_lines, 60):
            it.fail("FES never on long enough to kill %s during it (logs: %s)" % (service, tmp))
        t_kill = time.monotonic_ns()
        os.kill(pid, signal.SIGKILL)
        off = applied(fake_lines, t_kill, False, observe_s)
        if not off:
            it.fail("the device still stimulates %g s after %s was killed" % (observe_s, service))
        out.wait(r"stimulator_bridge.*output off", 1, t_kill)  # give the bridge's line time to come
        return (off[0] - t_kill) / 1e6, out, fake_lines, t_kill
    finally:
        stop(proc, fake)


def test_coordinator_kill():
    ms, out, fake_lines, t_kill = kill_during_fes("-coord", "aan_coordinator", 3)
    why = out.wait(r"stimulator_bridge.*output off: (.*)", 0, t_kill)
    reason = why[1].group(1) if why else "?"
    print("coordinator killed: device output at 0 after %.1f ms (bridge: %s)" % (ms, reason))
    if "watchdog" in fake_lines.text():
        it.fail("the device's watchdog fired: the bridge did not stop it")
    if "deadline" not in reason and "liveliness" not in reason:
        it.fail("the bridge's stop was not its command deadline or the lost writer: %s" % reason)
    if ms > KILL_BOUND_MS:
        it.fail("device at 0 %.1f ms after the kill (bound %.0f ms)" % (ms, KILL_BOUND_MS))
    print("ok: the bridge's own stop, within %.0f ms" % KILL_BOUND_MS)


def test_bridge_kill():
    ms, out, fake_lines, t_kill = kill_during_fes("-bridge", "stimulator_bridge", 5, restart_bridge=False)
    dog = fake_lines.wait(r"watchdog: no (valid packet|Ml_Get_Current_Data) for \d+ ms", 1, t_kill)
    print("bridge killed: device output at 0 after %.1f ms (%s)" %
          (ms, dog[1].group(0) if dog else "not by its watchdog"))
    if not dog:
        it.fail("the device stopped, but not by its watchdog")
    if ms > WATCHDOG_MS + 20:  # the last valid packet came before the kill
        it.fail("the device's watchdog stopped it %.1f ms after the kill (watchdog %.0f ms)" %
                (ms, WATCHDOG_MS))
    print("ok: the device's own watchdog stopped it within %.0f ms" % WATCHDOG_MS)


def test_error():
    tmp, dep_file, domain, bed, fake, fake_lines = setup("-error" + DEVICE, ["relaxed"] * 4, wait_limit_s=1.0)
    try:
        proc, out = launch(tmp, dep_file, domain, bed, "launch")
        wait_fes(fake_lines, tmp)
        time.sleep(0.3)
        if not stimulating_now(fake_lines, 60):
            it.fail("FES never on long enough for an electrode error during it (logs: %s)" % tmp)
        t_err = time.monotonic_ns()
        fake.stdin.write("error electrode\n")
        fake.stdin.flush()
        fault = out.wait(r"stimulator_bridge.*%s: device fault: (.*electrode.*)" % DEVICE, 3, t_err)
        safe = out.wait(r"stimulator_bridge.*output off: device fault", 3, t_err)
        if not fault or not safe:
            it.fail("no device fault and safe state after an electrode error (log %s/launch.log)" % tmp)
        print("electrode error: bridge fault after %.1f ms, outputs off after %.1f ms (%s)" %
              ((fault[0] - t_err) / 1e6, (safe[0] - t_err) / 1e6, fault[1].group(1)))
        stopped = out.wait(r"aan_coordinator.*(stimulator_bridge reports a fault|disarmed itself)", 5, t_err)
        if not stopped:
            it.fail("the coordinator did not stop the session on the stimulator's fault")
        print("ok: the coordinator stopped the session: %s" % stopped[1].group(1))
    finally:
        stop(proc, fake)


def test_unplug():
    tmp, dep_file, domain, bed, fake, fake_lines = setup("-unplug" + DEVICE, ["relaxed"])
    try:
        proc, out = launch(tmp, dep_file, domain, bed, "launch", ["--no-session"])
        if not out.wait(r"stimulator_bridge.*" + READY, 30):
            it.fail("the bridge never reached the device (log %s/launch.log)" % tmp)
        time.sleep(1.0)
        t_unplug = time.monotonic_ns()
        fake.stdin.write("unplug\n")
        fake.stdin.flush()
        lost = out.wait(r"stimulator_bridge.*%s: link lost: (.*)" % DEVICE, 3, t_unplug)
        if not lost:
            it.fail("no link loss reported after the pty closed")
        ms = (lost[0] - t_unplug) / 1e6
        print("unplugged: the bridge reported the link lost %.1f ms later (%s)" % (ms, lost[1].group(1)))
        if ms > UNPLUG_BOUND_MS:
            it.fail("link loss reported %.1f ms after the unplug (bound %.0f ms)" % (ms, UNPLUG_BOUND_MS))
        refused = out.wait(r"stimulator_bridge.*command \d+ refused: device fault", 3, t_unplug)
        if not refused:
            it.fail("the bridge did not refuse the coordinator's commands for the device fault")
        print("ok: the bridge refuses commands while the device is gone")
        # Plugged in again: the bridge opens the port again and reaches the device anew, disarmed.
        fake.stdin.write("plug\n")
        fake.stdin.flush()
        again = out.wait(r"stimulator_bridge.*" + READY, 5, t_unplug)
        if not again:
            it.fail("the bridge did not reach the device again after it was plugged back in")
        print("ok: plugged in again, the device answered anew %.0f ms after the unplug" %
              ((again[0] - t_unplug) / 1e6))
    finally:
        stop(proc, fake)


def main():
    tests = {"session": test_session, "coordinator": test_coordinator_kill, "bridge": test_bridge_kill,
             "error": test_error, "unplug": test_unplug}
    for name, t in tests.items():
        if ONLY in (None, name):
            print("== %s" % name)
            t()
    print("PASS")


if __name__ == "__main__":
    main()
