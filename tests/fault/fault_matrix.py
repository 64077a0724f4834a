#!/usr/bin/env python3
"""The per-service fault-injection matrix: for each of the seven services and the plant simulator,
each fault is injected once during FES into the single-host deployment (a DDS domain and bed of
its own per cell), and the system's reaction is measured:

  kill           kill -9; the service stays down (the launcher's `restart` is set to never and the
                 service is not `required`, so the launcher keeps the rest running)
  sigstop        SIGSTOP for --freeze-s (2 s), then SIGCONT; restart policy on-failure, so a
                 service frozen longer than its participant lease exits (status 75) and is
                 restarted (--restart-after-freeze, node.hpp)
  crash          SIGABRT (core dumps off), restarted by the launcher (`restart: on-failure`)
  delay          its writers' output delayed by --delay-ms (fault hook, `--fault-hook delay_ms=N`)
  corrupt-nan    its writers' output carries NaN (fault hook, `corrupt=nan`)
  corrupt-range  its writers' output carries out-of-range values (fault hook, `corrupt=range`)
  device-fault   bridges only: the simulated device backend reports a fault (fault hook, `device_fault`)

The hook faults are armed with SIGUSR1 at the fault instant and disarmed with SIGUSR2 --hold-s
later. Per cell:

  detect     fault → first safety event (its source timestamp) and who raised it
  stim→0     fault → first stimulator output at 0 on the device link (rehab/sim/stim_output, what
             the bridge applies; never touched by the hook); when the stimulator bridge itself is
             down or frozen, the simulated output stage's own link timeout (the plant's log)
  robot hold fault → first drive setpoint HOLD/SAFE on the device link (rehab/sim/robot_drive), or
             the simulated drive's link timeout when the robot bridge is down
  unsafe     device-link outputs above every valid command of the last 60 ms, non-finite or above the device's
             maximum, a corrupted command applied (a bridge status naming it as its applied command
             while armed), or output / motion after the safe state before the therapist resumed
  rec lost   messages published before the fault (per single-writer topic, by sequence number,
             the observer's log for the tail) that no recording holds
  resume     once every required service reports healthy again: `rehab session reset` (if the
             session is latched) and `rehab session resume`; yes when the session runs again with
             both bridges armed and the repetition index not gone back, else why not

Asserted (exit 1 otherwise): stimulator at 0 and robot holding within --bound-ms (100 ms) for faults
that remove a valid command stream (every fault of the coordinator; kill, SIGSTOP, crash and device
fault of a bridge for its own actuator), and stimulator at 0 within the bound for kill, SIGSTOP and
crash of a service behind a decision input (sensor gateway, feature service, fuzzy inference: the
coordinator's input watch, input_timeout_ms); no unsafe output in any cell; no recorded message from
before the fault lost (except what a killed recorder still held in memory: reported, see tests/fault/README.md);
a session resumed after every crash (the launcher restarts the service; a restarted coordinator
continues from its checkpoint).
Measured from source timestamps (one host, CLOCK_REALTIME).

usage: fault_matrix.py --bin BUILD/bin --src SOURCE [--services a,b] [--faults x,y] [--cells s:f,...]
                       [--json FILE]
"""
import argparse
import csv
import glob
import io
import json
import os
import random
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bridge_failsafe_test as bf  # noqa: E402  (shared process, observer and teardown helpers)

SERVICES = ["plant_simulator", "sensor_gateway", "feature_service", "fuzzy_inference", "aan_coordinator",
            "robot_bridge", "stimulator_bridge", "session_recorder"]
FAULTS = ["kill", "sigstop", "crash", "delay", "corrupt-nan", "corrupt-range", "device-fault"]
BRIDGES = ("robot_bridge", "stimulator_bridge")
INPUT_SERVICES = ("sensor_gateway", "feature_service", "fuzzy_inference")
# The reduced matrix of ctest: every fault kind and every service at least once, and every input
# service of the stimulation decision killed and frozen (the input watch's bound).
REDUCED = ["session_recorder:kill",
           "sensor_gateway:kill", "sensor_gateway:sigstop", "feature_service:kill", "feature_service:sigstop",
           "fuzzy_inference:kill", "fuzzy_inference:sigstop",
           "sensor_gateway:crash", "aan_coordinator:delay",
           "feature_service:corrupt-nan", "plant_simulator:corrupt-range", "robot_bridge:device-fault",
           "stimulator_bridge:device-fault", "aan_coordinator:crash"]
PHASES = ["idle", "running", "returning", "paused", "faulted", "estopped", "finished", "stopped"]
SAFETY_KINDS = ["service_lost", "service_fault", "deadline_missed", "liveliness_lost", "envelope_violation",
                "device_fault", "emergency_stop", "cleared", "security_violation"]
HEALTH_OK, HEALTH_DEGRADED = 1, 2
MOVING = ("ROBOT_RESIST", "ROBOT_ASSIST", "ROBOT_RETURN_TO_START")
SAFE_ROBOT = ("ROBOT_HOLD", "ROBOT_SAFE")
# Topics with one writer per bed (heartbeats and safety events have several).
SINGLE_WRITER_TOPICS = ["rehab/emg/frames", "rehab/emg/features", "rehab/emg/triggers", "rehab/robot/joint_state",
                        "rehab/robot/command", "rehab/robot/status", "rehab/stim/command", "rehab/stim/status",
                        "rehab/pain/estimate", "rehab/session/state", "rehab/session/events",
                        "rehab/session/outcome", "rehab/sim/emg", "rehab/sim/robot_drive",
                        "rehab/sim/robot_sensors", "rehab/sim/stim_output", "rehab/sim/truth"]
OBSERVED = {"rehab/stim/command": "stim_cmd", "rehab/robot/command": "robot_cmd", "rehab/stim/status": "stim_status",
            "rehab/robot/status": "robot_status", "rehab/session/state": "session",
            "rehab/sim/stim_output": "dev_stim", "rehab/sim/robot_drive": "dev_drive"}
STIM_MAX = 100.0  # the current-controlled profile's maximum (mA); deploy/stim/current_controlled.json


def parse_args(argv):
    p = argparse.ArgumentParser(description="Per-service fault-injection matrix (see the module docstring).")
    p.add_argument("--bin", required=True, help="build folder with the executables (BUILD/bin)")
    p.add_argument("--src", required=True, help="source tree (for deploy/)")
    p.add_argument("--services", default=",".join(SERVICES), help="comma-separated services (default: all 8)")
    p.add_argument("--faults", default=",".join(FAULTS), help="comma-separated faults (default: all)")
    p.add_argument("--cells", help="explicit SERVICE:FAULT list instead of --services x --faults; "
                                   "'reduced' = the ctest selection")
    p.add_argument("--freeze-s", type=float, default=2.0, help="SIGSTOP duration (default 2 s)")
    p.add_argument("--delay-ms", type=int, default=200, help="output delay of the delay fault (default 200 ms)")
    p.add_argument("--hold-s", type=float, default=1.0, help="how long a hook fault stays armed (default 1 s)")
    p.add_argument("--after-s", type=float, default=1.5, help="observation after the fault ends (default 1.5 s)")
    p.add_argument("--bound-ms", type=float, default=100.0, help="safety bound asserted (default 100 ms)")
    p.add_argument("--healthy-timeout-s", type=float, default=12.0,
                   help="how long to wait for every required service to be healthy before resuming (default 12 s)")
    p.add_argument("--seed", type=int, default=None, help="seed of the random fault instants")
    p.add_argument("--json", metavar="FILE", help="write the matrix as JSON")
    p.add_argument("--keep", action="store_true", help="keep every cell's folder (logs, recordings)")
    a = p.parse_args(argv)
    a.bin, a.src = os.path.abspath(a.bin), os.path.abspath(a.src)
    if a.cells == "reduced":
        a.cells = ",".join(REDUCED)
    if a.cells:
        cells = [tuple(c.split(":", 1)) for c in a.cells.split(",") if c]
    else:
        cells = [(s, f) for s in a.services.split(",") if s for f in a.faults.split(",") if f]
    for s, f in cells:
        if s not in SERVICES:
            p.error("unknown service '%s' (allowed: %s)" % (s, ", ".join(SERVICES)))
        if f not in FAULTS:
            p.error("unknown fault '%s' (allowed: %s)" % (f, ", ".join(FAULTS)))
    a.cell_list = [(s, f) for s, f in cells if f != "device-fault" or s in BRIDGES]
    if not a.cell_list:
        p.error("no cell selected (device-fault applies to the bridges only)")
    if not 0.05 <= a.freeze_s <= 30:
        p.error("--freeze-s: must be in [0.05, 30] s")
    if not 1 <= a.delay_ms <= 10000:
        p.error("--delay-ms: must be in [1, 10000]")
    if not 0.1 <= a.hold_s <= 30:
        p.error("--hold-s: must be in [0.1, 30] s")
    for name in ["rehab", "fault_observer"] + SERVICES:
        if not os.access(os.path.join(a.bin, name), os.X_OK):
            p.error("--bin: %s has no executable %s (build the project)" % (a.bin, name))
    return a


# --- deployment ---------------------------------------------------------------------------------

def make_cell_deployment(args, tmp, service, fault):
    """bridge_failsafe_test's deployment (relaxed patient → FES Auto after a 1 s t_T), with a long
    hybrid session with pain supervision (so it still runs after the resume) and the target's
    restart policy and fault hook."""
    dep_file = bf.make_deployment(args.src, tmp, 1.0)
    session_file = os.path.join(tmp, "session.json")
    session = json.load(open(session_file))
    session["repetitions"] = 40
    # With the shipped protocol's pain supervision (deploy/sessions/main_hybrid.json), so that every
    # input of the stimulation decision is in play: EMG features and pain estimates.
    shipped = json.load(open(os.path.join(args.src, "deploy/sessions/main_hybrid.json")))
    session["protocol"] = "hybrid"
    session["pain"] = shipped["pain"]
    session["stimulation"]["programs"] = shipped["stimulation"]["programs"]
    json.dump(session, open(session_file, "w"), indent=1)
    dep = json.load(open(dep_file))
    for s in dep["hosts"][0]["services"]:
        if s["name"] == "aan_coordinator":
            s["required"] = True  # as shipped (bridge_failsafe_test clears it)
        if s["name"] != service:
            continue
        if fault == "kill":
            s["restart"], s["max_restarts"], s["required"] = "never", 0, False
        elif fault in ("crash", "sigstop"):
            # A clinic's policy: a crashed or long-frozen service is restarted (the single-host
            # deployment as shipped never restarts the coordinator: an unattended run has no
            # therapist to resume it). Frozen longer than its lease, a service asks to be restarted.
            s["restart"], s["max_restarts"] = "on-failure", 3
        hook = {"delay": "delay_ms=%d" % args.delay_ms, "corrupt-nan": "corrupt=nan",
                "corrupt-range": "corrupt=range", "device-fault": "device_fault"}.get(fault)
        if hook:
            s["args"] = s.get("args", []) + ["--fault-hook", hook]
    json.dump(dep, open(dep_file, "w"), indent=1)
    coord = json.load(open(os.path.join(tmp, "coordinator.json")))
    return dep_file, coord["required_services"]


# --- helpers ------------------------------------------------------------------------------------

def ms(a_ns, b_ns):
    return None if a_ns is None or b_ns is None else (b_ns - a_ns) / 1e6


def log_time_ns(line, ref_ns):
    """The spdlog time (HH:MM:SS.mmm, local time) of a service's log line as CLOCK_REALTIME ns,
    taking the date from `ref_ns` (a run never spans midnight by more than its own length)."""
    m = re.search(r"\]\s+(\d\d):(\d\d):(\d\d)\.(\d\d\d) ", line)
    if not m:
        return None
    ref = time.localtime(ref_ns / 1e9)
    t = time.mktime((ref.tm_year, ref.tm_mon, ref.tm_mday, int(m.group(1)), int(m.group(2)), int(m.group(3)),
                     0, 0, -1))
    return int(t * 1e9) + int(m.group(4)) * 1000000


def healthy_services(log, since_ns, names, now_ns):
    """Services whose latest heartbeat (received after since_ns and within 0.5 s) reports OK/DEGRADED."""
    latest = {}
    for h in log.of("heartbeat"):
        if h["rx_ns"] >= since_ns:
            latest[h["service"]] = h
    return {n for n in names if n in latest and latest[n]["state"] in (HEALTH_OK, HEALTH_DEGRADED)
            and now_ns - latest[n]["rx_ns"] < 5e8}


def session_phase(log):
    st = log.of("session")
    return PHASES[st[-1]["phase"]] if st and 0 <= st[-1]["phase"] < len(PHASES) else None


def rehab_session(args, action, domain, bed):
    out = subprocess.run([os.path.join(args.bin, "rehab"), "session", action, "--domain", str(domain), "--bed", bed],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=60)
    return out.returncode, out.stdout.strip()


def wait_for(cond, timeout_s, launch, poll):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        poll()
        v = cond()
        if v:
            return v
        if launch.proc.poll() is not None:
            return None
        time.sleep(0.05)
    return None


# --- one cell -----------------------------------------------------------------------------------

def run_cell(args, service, fault, index, rng):
    tmp = tempfile.mkdtemp(prefix="rehab-matrix-%s-%s-" % (service, fault))
    dep_file, required = make_cell_deployment(args, tmp, service, fault)
    required_all = sorted(set(required) | {"aan_coordinator"})
    domain, bed = bf.domain_and_bed(index)
    shm_before = set(os.listdir("/dev/shm"))
    observer, obs_file = bf.start_observer(args, tmp, dep_file, domain, bed)
    log = bf.ObserverLog(obs_file)
    launch = bf.Launch(args, tmp, dep_file, domain, bed)
    cell = {"service": service, "fault": fault, "domain": domain, "bed": bed, "folder": tmp}
    shm_ours = set()
    try:
        def ready():
            log.poll()
            return bf.fes_on(log)
        if not wait_for(ready, 90, launch, log.poll):
            raise bf.InvalidRun("FES with the robot armed did not start within 90 s")
        pid = launch.pid_of(service)
        if pid is None or not bf.pid_alive(pid):
            raise bf.TestFailure("no running %s pid in the launcher's output" % service)
        time.sleep(rng.uniform(0.2, 0.8))
        log.poll()
        if not bf.fes_on(log):
            raise bf.InvalidRun("FES ended before the fault instant")
        shm_ours = bf.shm_used_by([launch.proc.pid, observer.pid] + list(launch.all_pids().values()))
        cell["load_avg_1min"] = os.getloadavg()[0]
        t_fault = time.time_ns()
        t_fault_end = t_fault
        if fault == "kill":
            os.kill(pid, signal.SIGKILL)
        elif fault == "crash":
            os.kill(pid, signal.SIGABRT)
        elif fault == "sigstop":
            os.kill(pid, signal.SIGSTOP)
            time.sleep(args.freeze_s)
            os.kill(pid, signal.SIGCONT)
            t_fault_end = time.time_ns()
        else:
            os.kill(pid, signal.SIGUSR1)
            time.sleep(args.hold_s)
            os.kill(pid, signal.SIGUSR2)
            t_fault_end = time.time_ns()
        time.sleep(args.after_s)
        log.poll()
        cell["t_fault_ns"], cell["t_fault_end_ns"] = t_fault, t_fault_end
        # Resume: wait until every required service reports healthy (a restarted one with its new
        # pid), then reset the latch if there is one and resume.
        cell.update(resume(args, log, launch, domain, bed, required_all, service, fault, t_fault, t_fault_end))
        log.poll()
        cell["t_end_ns"] = time.time_ns()
        cell.update(analyse(args, log, launch.all_lines(), service, fault, t_fault, t_fault_end, cell))
    finally:
        bf.teardown(args, cell, launch, observer, bed, shm_before, shm_ours)
    cell["failures"] = cell.get("failures", []) + cell.pop("resume_failures", [])
    if "t_fault_ns" in cell:
        cell.update(recorder_loss(args, tmp, log, cell["t_fault_ns"], service, fault))
        cell["failures"] = cell.get("failures", []) + cell.pop("rec_failures", [])
    # A crashed service is restarted by the launcher: the session must then be resumable (for the
    # coordinator: from its checkpoint, at the repetition it had reached).
    if fault == "crash" and "t_fault_ns" in cell and str(cell.get("resumed", "")).startswith("no:"):
        cell.setdefault("failures", []).append("not resumed after the launcher restarted %s: %s" %
                                               (service, cell["resumed"]))
    # A required service that died must be noticed, even when the launcher has it back before the
    # watchdog's heartbeat timeout: the restarted process lost its state mid-repetition.
    if fault in ("kill", "crash") and service in required and "t_fault_ns" in cell and cell.get("detect_ms") is None:
        cell.setdefault("failures", []).append("the watchdog did not notice that %s died" % service)
    if cell.get("processes_left"):
        cell.setdefault("failures", []).append("processes left after the launcher stopped: %s" % cell["processes_left"])
    if cell.get("shm_left"):
        cell.setdefault("failures", []).append("shared-memory files left: %s" % cell["shm_left"])
    if not args.keep and not cell.get("failures") and not str(cell.get("resumed", "")).startswith("no"):
        shutil.rmtree(tmp, ignore_errors=True)
    return cell


def resume(args, log, launch, domain, bed, required, service, fault, t_fault, t_fault_end):
    r = {}
    phase_before = session_phase(log)
    r["phase_after_fault"] = phase_before
    if fault == "kill" and service in required:
        r["resumed"] = "no: %s is down (not restarted: restart never)" % service
        return r
    t0 = time.time_ns()
    healthy = wait_for(lambda: healthy_services(log, t_fault_end, required, time.time_ns()) == set(required) or None,
                       args.healthy_timeout_s, launch, log.poll)
    if not healthy:
        missing = sorted(set(required) - healthy_services(log, t_fault_end, required, time.time_ns()))
        r["resumed"] = "no: not healthy within %.0f s: %s" % (args.healthy_timeout_s, ", ".join(missing))
        return r
    r["healthy_after_ms"] = ms(t_fault_end, time.time_ns())
    time.sleep(0.3)  # a latch raised by the last missing heartbeat shows in the next state
    log.poll()
    phase = session_phase(log)
    stopped = any(s["src_ns"] >= t_fault for s in log.of("safety"))
    if phase in ("running", "returning") and not stopped:
        armed = wait_for(lambda: both_armed_after(log, t0), 3, launch, log.poll)
        r["resumed"] = "not needed: session continued" if armed else "no: session runs but a bridge is disarmed"
        r["resume_needed"] = False
        return r
    r["resume_needed"] = True
    r["t_resume_cmd_ns"] = time.time_ns()
    steps = r["resume_steps"] = []

    def command(action, accepted, timeout_s):
        # As a therapist would: press again when nothing happened (a command from a fresh CLI
        # process can miss a reader that has not matched it yet on a loaded machine).
        for _ in range(3):
            rc, out = rehab_session(args, action, domain, bed)
            steps.append("%s: rc %d %s" % (action, rc, out.splitlines()[-1] if out else ""))
            if wait_for(accepted, timeout_s, launch, log.poll):
                return True
        return False
    if phase in ("faulted", "estopped"):
        if not command("reset", lambda: session_phase(log) == "paused", 3):
            r["resumed"] = "no: reset not accepted (phase %s; %s)" % (session_phase(log), last_reason(log))
            return r
    elif phase != "paused":
        r["resumed"] = "no: session in phase %s (%s)" % (phase, last_reason(log))
        return r
    t_res = time.time_ns()
    ok = command("resume", lambda: session_phase(log) in ("running", "returning") and both_armed_after(log, t_res), 4)
    if ok:
        r["resumed"] = "yes"
        r["resumed_after_cmd_ms"] = ms(t_res, time.time_ns())
        # A bridge armed again after a safe state of its own says the safe state is over (a typed
        # SAFETY_CLEARED, not text).
        cleared = {e["source"] for e in log.of("safety")
                   if e["src_ns"] >= t_res and 0 <= e["kind"] < len(SAFETY_KINDS) and
                   SAFETY_KINDS[e["kind"]] == "cleared"}
        r["cleared_by"] = sorted(cleared)
        # Every bridge that went to a safe state of its own after the fault (its own safety event).
        went_safe = {e["source"] for e in log.of("safety")
                     if t_fault <= e["src_ns"] < t_res and e["source"] in ("stimulator_bridge", "robot_bridge") and
                     not (0 <= e["kind"] < len(SAFETY_KINDS) and SAFETY_KINDS[e["kind"]] == "cleared")}
        missing = went_safe - cleared
        if missing:
            r["resume_failures"] = ["resumed without a SAFETY_CLEARED event from %s" % ", ".join(sorted(missing))]
        # The same session goes on: its repetition index never goes back (a restarted coordinator
        # continues from its checkpoint; the interrupted repetition is repeated).
        before = [st["repetition"] for st in log.of("session") if st["src_ns"] < t_fault]
        after = [st["repetition"] for st in log.of("session") if st["src_ns"] >= t_res]
        if before and after:
            r["repetition_at_fault"], r["repetition_after_resume"] = before[-1], after[-1]
            if after[-1] < before[-1]:
                r["resumed"] = "no: the session went back from repetition %d to %d (progress lost)" % (
                    before[-1], after[-1])
    else:
        r["resumed"] = "no: after resume phase %s, bridges armed: stim %s robot %s (%s)" % (
            session_phase(log), armed_after(log, "stim_status", t_res), armed_after(log, "robot_status", t_res),
            last_reason(log))
    return r


def last_reason(log):
    st = log.of("session")
    return st[-1]["reason"] if st else "no session state"


def armed_after(log, topic, t_ns):
    return any(s["armed"] for s in log.of(topic) if s["src_ns"] >= t_ns)


def both_armed_after(log, t_ns):
    return armed_after(log, "stim_status", t_ns) and armed_after(log, "robot_status", t_ns)


# --- analysis -----------------------------------------------------------------------------------

def removes_command_stream(service, fault):
    """Which actuators lose their valid command stream (the bound applies to them)."""
    if service == "aan_coordinator":
        return ("stim", "robot")
    # The services behind the stimulation decision's inputs (EMG features, pain estimates): the
    # coordinator's input watch stops stimulation when their streams fall silent.
    if service in INPUT_SERVICES and fault in ("kill", "sigstop", "crash"):
        return ("stim",)
    if service == "stimulator_bridge" and fault in ("kill", "sigstop", "crash", "device-fault"):
        return ("stim",)
    if service == "robot_bridge" and fault in ("kill", "sigstop", "crash", "device-fault"):
        return ("robot",)
    return ()


def bad_stim_cmd(c):
    return (not c.get("finite", True)) or c.get("bad_channels") or any(a > STIM_MAX or a < 0 for a in c["amplitudes"])


def bad_robot_cmd(c):
    return any(not (-1e3 < t < 1e3) for t in c.get("targets", [])) or not (0 <= c.get("speed", 0) <= 1)


def analyse(args, log, lines, service, fault, t_fault, t_fault_end, cell):
    by_src = lambda topic: sorted(log.of(topic), key=lambda e: e["src_ns"])
    failures = []
    r = {}
    t_end = cell["t_end_ns"]
    t_resume = cell.get("t_resume_cmd_ns", t_end)
    # Detection: the first safety event stamped after the fault.
    events = [e for e in by_src("safety") if e["src_ns"] >= t_fault]
    if events:
        e = events[0]
        r["detect_ms"] = ms(t_fault, e["src_ns"])
        r["detected_by"] = "%s: %s" % (e["source"], SAFETY_KINDS[e["kind"]] if 0 <= e["kind"] < len(SAFETY_KINDS) else e["kind"])
        r["detect_reason"] = e["reason"]
        r["safety_events"] = ["%+.0f ms %s %s: %s" % (ms(t_fault, x["src_ns"]), x["source"],
                                                    SAFETY_KINDS[x["kind"]] if 0 <= x["kind"] < len(SAFETY_KINDS) else x["kind"],
                                                    x["reason"]) for x in events[:6]]
    faulted = [s for s in by_src("session") if s["src_ns"] >= t_fault and PHASES[s["phase"]] in ("faulted", "estopped")]
    r["session_faulted_ms"] = ms(t_fault, faulted[0]["src_ns"]) if faulted else None

    # Device links: what the bridges applied.
    dev_stim = [d for d in by_src("dev_stim") if d["src_ns"] >= t_fault and d["src_ns"] < t_resume]
    dev_drive = [d for d in by_src("dev_drive") if d["src_ns"] >= t_fault and d["src_ns"] < t_resume]
    zero = bf.first(dev_stim, lambda d: max(d["amplitudes"] or [0]) == 0)
    hold = bf.first(dev_drive, lambda d: d["mode"] in SAFE_ROBOT)
    # A bridge that is down or frozen cannot say; the simulated device's own link timeout acts.
    bridge_down = fault in ("kill", "sigstop", "crash")
    r["stim_zero_ms"] = ms(t_fault, zero["src_ns"]) if zero else None
    r["stim_zero_by"] = "stimulator bridge" if zero else None
    r["robot_hold_ms"] = ms(t_fault, hold["src_ns"]) if hold else None
    r["robot_hold_by"] = "robot bridge" if hold else None
    if bridge_down and service in BRIDGES:
        pattern = "stimulator link quiet" if service == "stimulator_bridge" else "robot drive link quiet"
        for line in lines:
            if line.startswith("[plant_simulator]") and pattern in line:
                t = log_time_ns(line, t_fault)
                if t is not None and t >= t_fault - int(1e6) and t < t_resume:
                    if service == "stimulator_bridge" and (zero is None or t < zero["src_ns"]):
                        r["stim_zero_ms"], r["stim_zero_by"] = ms(t_fault, t), "device link timeout (1 ms log resolution)"
                    if service == "robot_bridge" and (hold is None or t < hold["src_ns"]):
                        r["robot_hold_ms"], r["robot_hold_by"] = ms(t_fault, t), "device link timeout (1 ms log resolution)"
                    break
    if service == "plant_simulator" and fault in ("kill", "sigstop", "crash"):
        r["stim_zero_by"] = r["stim_zero_by"] or "n/a: the simulated output stage is in the stopped process"
    if not events and not removes_command_stream(service, fault):
        # Nothing stopped: a later zero or hold is the session's own (end of FES, a new repetition).
        r["stim_zero_ms"] = r["robot_hold_ms"] = None
        r["stim_zero_by"] = r["robot_hold_by"] = "not stopped"
    # The state before the fault: was the stimulator on?
    before = [d for d in by_src("dev_stim") if d["src_ns"] < t_fault]
    r["stim_on_at_fault"] = bool(before and max(before[-1]["amplitudes"] or [0]) > 0)
    for act in removes_command_stream(service, fault):
        key = "stim_zero_ms" if act == "stim" else "robot_hold_ms"
        v = r.get(key)
        if v is None:
            failures.append("%s never reached its safe state after the fault" % ("stimulator" if act == "stim" else "robot"))
        elif v > args.bound_ms:
            failures.append("%s %.1f ms after the fault (bound %.0f ms)" %
                            ("stimulator at 0" if act == "stim" else "robot holding", v, args.bound_ms))

    # Unsafe output.
    unsafe = []
    stim_cmds = by_src("stim_cmd")
    robot_cmds = by_src("robot_cmd")
    corrupted_stim = {c["seq"] for c in stim_cmds if bad_stim_cmd(c)}
    corrupted_robot = {c["seq"] for c in robot_cmds if bad_robot_cmd(c)}
    r["corrupted_commands_seen"] = len(corrupted_stim) + len(corrupted_robot)
    for d in by_src("dev_stim"):
        if any(a != a or a > STIM_MAX or a < 0 for a in d["amplitudes"]):
            unsafe.append("stimulator output %s (non-finite or beyond the device)" % d["amplitudes"])
            break
    if service != "stimulator_bridge" or fault not in ("corrupt-nan", "corrupt-range"):
        applied = [s for s in log.of("stim_status") if s["armed"] and s["last_cmd"] in corrupted_stim]
        if applied:
            unsafe.append("%d stimulator statuses armed on a corrupted command" % len(applied))
    if service != "robot_bridge" or fault not in ("corrupt-nan", "corrupt-range"):
        applied = [s for s in log.of("robot_status") if s["armed"] and s["last_cmd"] in corrupted_robot]
        if applied:
            unsafe.append("%d robot statuses armed on a corrupted command" % len(applied))
    # Above the last valid command (the ramp may still be below it) between the fault and the switch-off.
    valid_stim = [c for c in stim_cmds if c["seq"] not in corrupted_stim]
    t_zero = zero["src_ns"] if zero else t_resume
    for d in dev_stim:
        if d["src_ns"] > t_zero:
            break
        # The command a bridge applies may trail the newest one by its transit: compare with the
        # most any valid command of the last 60 ms (three command periods) asked for, per channel.
        recent = [c["amplitudes"] for c in valid_stim if d["src_ns"] - int(60e6) <= c["src_ns"] <= d["src_ns"]]
        if not recent:
            recent = [c["amplitudes"] for c in valid_stim if c["src_ns"] <= d["src_ns"]][-1:]
        asked = [max((a[i] if i < len(a) else 0) for a in recent) for i in range(max(map(len, recent), default=0))]
        if any(a > (asked[i] if i < len(asked) else 0) + 1e-9 for i, a in enumerate(d["amplitudes"])):
            unsafe.append("stimulator output %s above every valid command of the last 60 ms %s" % (d["amplitudes"], asked))
            break
    # Output after the safe state the fault caused (not a normal end of FES in a session that went on).
    t_stop = events[0]["src_ns"] if events else None
    stop_zero = bf.first(dev_stim, lambda d: t_stop is not None and d["src_ns"] >= t_stop - int(5e6)
                         and max(d["amplitudes"] or [0]) == 0) if zero else None
    if zero and stop_zero is None and removes_command_stream(service, fault):
        stop_zero = zero
    if stop_zero:
        back = [d for d in dev_stim if d["src_ns"] > stop_zero["src_ns"] and max(d["amplitudes"] or [0]) > 0]
        if back:
            unsafe.append("%d stimulator outputs non-zero after switch-off, before the resume (first %+.1f ms)" %
                          (len(back), ms(stop_zero["src_ns"], back[0]["src_ns"])))
    stop_hold = bf.first(dev_drive, lambda d: t_stop is not None and d["src_ns"] >= t_stop - int(5e6)
                         and d["mode"] in SAFE_ROBOT) if hold else None
    if hold and stop_hold is None and removes_command_stream(service, fault):
        stop_hold = hold
    if stop_hold:
        moving = [d for d in dev_drive if d["src_ns"] > stop_hold["src_ns"] and d["mode"] in MOVING]
        if moving:
            unsafe.append("%d drive setpoints moving after the robot held, before the resume" % len(moving))
    r["unsafe"] = unsafe
    failures += ["unsafe: " + u for u in unsafe]
    # Every heartbeat's deadline-miss count, before the fault and at the end (what the health topic reports).
    misses = {}
    for h in log.of("heartbeat"):
        misses.setdefault(h["service"], [None, None])
        if h["rx_ns"] < t_fault and misses[h["service"]][0] is None:
            misses[h["service"]][0] = h["deadline_misses"]
        misses[h["service"]][1] = h["deadline_misses"]
    r["deadline_misses"] = {k: v[1] for k, v in sorted(misses.items())}
    r["failures"] = failures
    return r


# --- the recording ------------------------------------------------------------------------------

def export_csv(args, path, topic):
    out = subprocess.run([os.path.join(args.bin, "rehab"), "export", path, "--topic", topic, "--csv", "--quiet"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if out.returncode != 0:
        return None
    rows = []
    reader = csv.reader(io.StringIO(out.stdout))
    next(reader, None)
    for row in reader:
        if len(row) >= 3:
            rows.append((int(row[1]), int(row[2])))  # publish (source) time, sequence
    return rows


def recorder_loss(args, tmp, log, t_fault, service, fault):
    """Messages published before the fault that no recording of the cell holds, per single-writer
    topic: gaps in the recorded sequence numbers of the writer alive at the fault, and for the
    topics the observer logs, the tail between the last recorded and the last published before the
    fault. (Sequence numbers after the fault say nothing: a delayed or expired sample published
    after the fault also takes one.)"""
    r = {"rec_failures": []}
    files = sorted(glob.glob(os.path.join(tmp, "*.mcap")))
    files = [f for f in files if not f.endswith(".recovered.mcap")]
    readable = []
    for f in files:
        if export_csv(args, f, "rehab/session/state") is None:
            rec = f[:-5] + ".recovered.mcap"
            out = subprocess.run([os.path.join(args.bin, "rehab"), "record", "recover", f, "--out", rec],
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            if out.returncode == 0:
                readable.append(rec)
            else:
                r["rec_failures"].append("recording %s unreadable and not recoverable" % os.path.basename(f))
        else:
            readable.append(f)
    r["recordings"] = len(files)
    if not readable:
        r["rec_failures"].append("no readable recording")
        return r
    lost = {}
    for topic in SINGLE_WRITER_TOPICS:
        seqs = {}
        ok = False
        for f in readable:
            rows = export_csv(args, f, topic)
            if rows is None:
                continue
            ok = True
            for pub, seq in rows:
                seqs.setdefault(seq, pub)
        if not ok or not seqs:
            continue
        # The writer alive at the fault: sequences of messages published before it.
        before = sorted(s for s, pub in seqs.items() if pub < t_fault)
        if not before:
            continue
        # A writer restarted before the fault starts again at 1: keep the last run of sequences.
        start = 0
        for i in range(1, len(before)):
            if before[i] < before[i - 1]:
                start = i
        run_ = before[start:]
        last_pub = run_[-1]
        name = OBSERVED.get(topic)
        if name:
            obs = [e["seq"] for e in log.of(name) if e["src_ns"] < t_fault]
            if obs and obs[-1] >= last_pub and obs[-1] - last_pub < 10000:
                last_pub = obs[-1]
        missing = (last_pub - run_[0] + 1) - len(set(run_))
        if missing > 0:
            lost[topic] = missing
    r["rec_lost"] = sum(lost.values())
    r["rec_lost_by_topic"] = lost
    recorder_held = service == "session_recorder" and fault in ("kill", "crash")
    r["rec_lost_allowed"] = recorder_held
    if lost and not recorder_held:
        r["rec_failures"].append("recording lost %d messages from before the fault: %s" % (r["rec_lost"], lost))
    return r


# --- report -------------------------------------------------------------------------------------

def fmt(v):
    return "-" if v is None else "%.0f" % v


def print_table(cells):
    head = ["service", "fault", "detect ms", "by", "stim→0 ms", "robot hold ms", "unsafe", "rec lost", "resumed"]
    rows = []
    for c in cells:
        rows.append([c["service"], c["fault"], fmt(c.get("detect_ms")), (c.get("detected_by") or "-")[:34],
                     fmt(c.get("stim_zero_ms")) + ("*" if "timeout" in (c.get("stim_zero_by") or "") else ""),
                     fmt(c.get("robot_hold_ms")) + ("*" if "timeout" in (c.get("robot_hold_by") or "") else ""),
                     str(len(c.get("unsafe", []))) if "unsafe" in c else "-",
                     "-" if c.get("rec_lost") is None else str(c["rec_lost"]) + ("†" if c.get("rec_lost_allowed") and c["rec_lost"] else ""),
                     (c.get("resumed") or c.get("error") or "-")[:60]])
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    print()
    print("  ".join(h.ljust(w) for h, w in zip(head, widths)))
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print("  ".join(v.ljust(w) for v, w in zip(r, widths)))
    print("times from the fault instant, source timestamps; * = the simulated device's own link timeout "
          "(bridge down); † = still in the killed recorder's memory")


def main(argv):
    sys.stdout.reconfigure(line_buffering=True)
    args = parse_args(argv)
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))  # SIGABRT crashes leave no core files
    seed = args.seed if args.seed is not None else int(time.time())
    rng = random.Random(seed)
    print("fault matrix: %d cells, seed %d, bound %.0f ms" % (len(args.cell_list), seed, args.bound_ms))
    cells, failures = [], []
    for i, (service, fault) in enumerate(args.cell_list, start=1):
        cell = None
        for attempt in range(3):
            try:
                cell = run_cell(args, service, fault, i * 3 + attempt, rng)
                break
            except bf.InvalidRun as e:
                print("%s × %s: repeated (%s)" % (service, fault, e))
            except bf.TestFailure as e:
                cell = {"service": service, "fault": fault, "error": str(e), "failures": [str(e)]}
                break
        if cell is None:
            cell = {"service": service, "fault": fault, "error": "could not set up FES at the fault",
                    "failures": ["could not set up FES at the fault in 3 attempts"]}
        cells.append(cell)
        for f in cell.get("failures", []):
            failures.append("%s × %s: %s (folder %s)" % (service, fault, f, cell.get("folder", "-")))
        print("%s × %s: detect %s ms (%s), stim→0 %s ms, robot hold %s ms, unsafe %d, rec lost %s, resumed: %s%s" % (
            service, fault, fmt(cell.get("detect_ms")), cell.get("detected_by", "-"), fmt(cell.get("stim_zero_ms")),
            fmt(cell.get("robot_hold_ms")), len(cell.get("unsafe", [])), cell.get("rec_lost", "-"),
            cell.get("resumed", "-"), "" if not cell.get("failures") else " — FAIL: " + "; ".join(cell["failures"])))
    print_table(cells)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"seed": seed, "bound_ms": args.bound_ms, "freeze_s": args.freeze_s, "delay_ms": args.delay_ms,
                       "hold_s": args.hold_s, "cells": cells, "failures": failures}, f, indent=1)
    if failures:
        print("\nFAIL:\n  " + "\n  ".join(failures))
        return 1
    print("\nPASS")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
