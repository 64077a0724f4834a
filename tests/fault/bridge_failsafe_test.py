#!/usr/bin/env python3
"""Fault test of the bridges' own fail-safe: while FES is on, the AAN coordinator is killed
(SIGKILL) or frozen (SIGSTOP for 1 s, then SIGCONT). The bridges must reach their safe state on
their own — every stimulator channel at 0 and the robot holding (HOLD or SAFE, disarmed) — within
100 ms of the coordinator's last command, and stay disarmed after a frozen coordinator resumes.

Each run starts the single-host deployment on a DDS domain and bed of its own (a temporary copy of
deploy/ with absolute paths, the simulated patient scripted `relaxed` so FES Auto runs for
seconds), with fault_observer logging every actuator command and status. Times are taken from the
samples' own source timestamps (CLOCK_REALTIME, one host): the coordinator's stamp on its last
command and the bridge's stamp on its first safe status. The bridges and the coordinator run at
SCHED_FIFO priority, the observer does not, so on a loaded machine the observer's receive times
are late by the observer's own scheduling delay; those are reported next to them, not asserted.

usage: bridge_failsafe_test.py --bin BUILD/bin --src SOURCE --fault kill|sigstop [--runs N]
"""
import argparse
import json
import os
import random
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
import rehab_security  # noqa: E402

# Every deployment runs with DDS Security: this test process has an identity store of its own.
rehab_security.use_test_store()

SAFE_ROBOT_MODES = ("ROBOT_HOLD", "ROBOT_SAFE")


class TestFailure(Exception):
    pass


class InvalidRun(Exception):
    """The run could not set up the situation to test (no FES at the fault); it is repeated."""


def parse_args(argv):
    p = argparse.ArgumentParser(
        description="Kill (SIGKILL) or freeze (SIGSTOP/SIGCONT) the AAN coordinator during FES and "
                    "measure the time to the bridges' safe state.")
    p.add_argument("--bin", required=True, help="build folder with the executables (BUILD/bin)")
    p.add_argument("--src", required=True, help="source tree (for deploy/)")
    p.add_argument("--fault", required=True, choices=["kill", "sigstop"], help="the fault to inject")
    p.add_argument("--runs", type=int, default=3, help="number of valid runs (default 3; the full matrix uses 20)")
    p.add_argument("--freeze-s", type=float, default=1.0, help="SIGSTOP duration (default 1 s)")
    p.add_argument("--after-s", type=float, default=2.5,
                   help="observation after the fault / after SIGCONT (default 2.5 s; at least 2 s is checked)")
    p.add_argument("--bound-ms", type=float, default=100.0, help="safety bound asserted (default 100 ms)")
    p.add_argument("--wait-limit-s", type=float, default=1.0, help="session t_T, so FES Auto starts early (default 1 s)")
    p.add_argument("--seed", type=int, default=None, help="seed of the random fault instants")
    p.add_argument("--json", metavar="FILE", help="also write every run's figures as JSON")
    p.add_argument("--keep", action="store_true", help="keep the temporary folders (logs) of passing runs")
    a = p.parse_args(argv)
    a.bin, a.src = os.path.abspath(a.bin), os.path.abspath(a.src)
    if a.runs < 1:
        p.error("--runs: must be at least 1")
    if a.after_s < 2.0:
        p.error("--after-s: must be at least 2 s (the stay-disarmed check covers 2 s)")
    if not 0.05 <= a.freeze_s <= 30:
        p.error("--freeze-s: must be in [0.05, 30] s")
    if not 0.5 <= a.wait_limit_s <= 120:
        p.error("--wait-limit-s: must be in [0.5, 120] s (the session's allowed t_T)")
    for name in ("rehab", "fault_observer", "aan_coordinator", "robot_bridge", "stimulator_bridge"):
        if not os.access(os.path.join(a.bin, name), os.X_OK):
            p.error("--bin: %s has no executable %s (build the project)" % (a.bin, name))
    if not os.path.isfile(os.path.join(a.src, "deploy", "single_host.json")):
        p.error("--src: %s has no deploy/single_host.json" % a.src)
    return a


# --- deployment ---------------------------------------------------------------------------------

def make_deployment(src, tmp, wait_limit_s):
    """The single-host deployment with absolute paths in `tmp`. Changed from deploy/: the patient is
    `relaxed` (no EMG trigger → FES Auto after t_T, for seconds), t_T is short, the coordinator is
    not `required` (so its death does not make the launcher stop the rest: the bridges must act
    alone) and the launcher does not exit when the session faults."""
    deploy = os.path.join(src, "deploy")
    load = lambda rel: json.load(open(os.path.join(deploy, rel)))
    session = load("sessions/knee_extension_aan.json")
    session["name"] = "fault test: relaxed patient, FES Auto"
    session["repetitions"] = 3
    session["exercise"]["path"].update({"length_m": 0.20, "assist_speed_m_s": 0.08, "return_speed_m_s": 0.12})
    session["aan"]["wait_limit_s"] = wait_limit_s
    session["robot"]["rest_s"] = 0.5
    session["calibration"]["enabled"] = False  # FES Auto from the first repetition on
    files = {"session.json": session}
    sim = load("sim/knee_extension_patient.json")
    sim["script"] = ["relaxed"]
    files["sim.json"] = sim
    coord = load("coordinator/main.json")
    coord["session"] = os.path.join(tmp, "session.json")
    coord["checkpoint_dir"] = tmp
    files["coordinator.json"] = coord
    rec = load("recorder/all_topics.json")
    rec["output_dir"] = tmp
    rec["metadata_files"] = [coord["session"]]
    files["recorder.json"] = rec
    dep = load("single_host.json")
    dep["hosts"][0]["services"] = [s for s in dep["hosts"][0]["services"] if "config" in s]  # not the console
    local = {"plant_simulator": "sim.json", "aan_coordinator": "coordinator.json",
             "session_recorder": "recorder.json"}
    for s in dep["hosts"][0]["services"]:
        s["config"] = os.path.join(tmp, local[s["name"]]) if s["name"] in local else \
            os.path.join(deploy, s["config"])
        if s["name"] == "aan_coordinator":
            s["restart"] = "never"
            s["required"] = False
    dep["session"]["autostart"] = True
    dep["session"]["exit_when_finished"] = False
    files["deployment.json"] = dep
    for name, content in files.items():
        with open(os.path.join(tmp, name), "w") as f:
            json.dump(content, f, indent=1)
    return os.path.join(tmp, "deployment.json")


def domain_and_bed(run):
    # Domains 200-231 (the integration tests take 100-199); the bed name is unique per run anyway,
    # and each bed is its own DDS partition.
    pid = os.getpid()
    return 200 + (pid + run) % 32, "fault%d_%d" % (pid, run)


# --- processes ----------------------------------------------------------------------------------

def pid_alive(pid):
    try:
        with open("/proc/%d/stat" % pid) as f:
            return f.read().rsplit(")", 1)[-1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError):
        return False


def processes_with_arg(text):
    """Pids whose command line contains `text` (our unique bed id), besides ourselves."""
    found = []
    for d in os.listdir("/proc"):
        if not d.isdigit() or int(d) == os.getpid():
            continue
        try:
            with open("/proc/%s/cmdline" % d, "rb") as f:
                args = f.read().split(b"\0")
        except OSError:
            continue
        if text.encode() in args and pid_alive(int(d)):
            found.append(int(d))
    return found


def shm_used_by(pids):
    """/dev/shm files that these processes have mapped or open."""
    used = set()
    for pid in pids:
        try:
            with open("/proc/%d/maps" % pid) as f:
                for line in f:
                    m = re.search(r"/dev/shm/(\S+)", line)
                    if m:
                        used.add(m.group(1))
            for fd in os.listdir("/proc/%d/fd" % pid):
                try:
                    target = os.readlink("/proc/%d/fd/%s" % (pid, fd))
                except OSError:
                    continue
                if target.startswith("/dev/shm/"):
                    used.add(target[len("/dev/shm/"):].split(" ")[0])
        except OSError:
            continue
    return used


class Launch:
    """`rehab launch` with its output collected (and written to launch.log) by a thread."""

    def __init__(self, args, tmp, dep_file, domain, bed):
        self.lines = []
        self.pids = {}
        self.lock = threading.Lock()
        self.log = open(os.path.join(tmp, "launch.log"), "w")
        self.proc = subprocess.Popen([os.path.join(args.bin, "rehab"), "launch", dep_file, "--domain",
                                      str(domain), "--bed", bed], stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, bufsize=1)
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        for line in self.proc.stdout:
            self.log.write(line)
            self.log.flush()
            m = re.search(r"started (\S+) \(pid (\d+)\)", line)
            with self.lock:
                self.lines.append(line.rstrip("\n"))
                if m:
                    self.pids[m.group(1)] = int(m.group(2))

    def pid_of(self, service):
        with self.lock:
            return self.pids.get(service)

    def all_pids(self):
        with self.lock:
            return dict(self.pids)

    def all_lines(self):
        with self.lock:
            return list(self.lines)

    def saw(self, pattern):
        with self.lock:
            return any(re.search(pattern, l) for l in self.lines)

    def stop(self, timeout=60):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise TestFailure("rehab launch did not stop within %d s of SIGTERM" % timeout)
        finally:
            self.thread.join(timeout=5)
            self.log.close()
        return self.proc.returncode


class ObserverLog:
    """fault_observer's JSON lines, read incrementally while the deployment runs."""

    def __init__(self, path):
        self.path = path
        self.entries = []
        self._offset = 0
        self._partial = ""

    def poll(self):
        try:
            with open(self.path) as f:
                f.seek(self._offset)
                data = f.read()
                self._offset = f.tell()
        except FileNotFoundError:
            return
        data = self._partial + data
        lines = data.split("\n")
        self._partial = lines.pop()
        for line in lines:
            if line.strip():
                self.entries.append(json.loads(line))

    def of(self, topic):
        return [e for e in self.entries if e["topic"] == topic]


# --- one run ------------------------------------------------------------------------------------

def wait_until(cond, timeout_s, what, launch):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return
        if launch.proc.poll() is not None:
            raise TestFailure("rehab launch exited (%s) while waiting for %s" % (launch.proc.returncode, what))
        time.sleep(0.02)
    raise TestFailure("timed out after %.0f s waiting for %s" % (timeout_s, what))


def fes_on(log):
    """The latest stimulator status has a channel above 0 and the latest robot status is armed."""
    stim = log.of("stim_status")
    robot = log.of("robot_status")
    return bool(stim and robot and stim[-1]["armed"] and max(stim[-1]["outputs"] or [0]) > 0
                and robot[-1]["armed"])


def start_observer(args, tmp, dep_file, domain, bed):
    """The fault observer of a bed, as its read-only observer identity (issued with the deployment's)."""
    rehab_security.prepare(args.bin, dep_file, bed, extra=["observer." + bed])
    obs_file = os.path.join(tmp, "observer.jsonl")
    observer = subprocess.Popen([os.path.join(args.bin, "fault_observer"), "--domain", str(domain), "--bed",
                                 bed, "--out", obs_file], stdout=subprocess.DEVNULL,
                                stderr=open(os.path.join(tmp, "observer.err"), "w"))
    return observer, obs_file


def run_once(args, run, rng):
    tmp = tempfile.mkdtemp(prefix="rehab-fault-%s-" % args.fault)
    dep_file = make_deployment(args.src, tmp, args.wait_limit_s)
    domain, bed = domain_and_bed(run)
    shm_before = set(os.listdir("/dev/shm"))
    observer, obs_file = start_observer(args, tmp, dep_file, domain, bed)
    log = ObserverLog(obs_file)
    launch = Launch(args, tmp, dep_file, domain, bed)
    result = {"run": run, "domain": domain, "bed": bed, "folder": tmp}
    ok = False
    shm_ours = set()
    try:
        def ready():
            log.poll()
            # Armed once and then disarmed before any fault: the bridges stopped on their own
            # (e.g. the coordinator's commands paused for 50 ms on a loaded machine). The system
            # did the right thing, but the situation under test is gone; the run is repeated.
            for topic in ("robot_status", "stim_status"):
                sts = log.of(topic)
                armed_at = first(range(len(sts)), lambda i: sts[i]["armed"])
                if armed_at is not None:
                    stop = first(sts[armed_at:], lambda s: not s["armed"])
                    if stop is not None:
                        raise InvalidRun("%s disarmed on its own before the fault: %s" %
                                         (topic.split("_")[0], stop["reason"]))
            return fes_on(log)
        wait_until(ready, 90, "FES on (a stimulator channel above 0) with the robot armed", launch)
        coord = launch.pid_of("aan_coordinator")
        if coord is None or not pid_alive(coord):
            raise TestFailure("no running aan_coordinator pid in the launcher's output")
        # A random instant within the FES phase, so the fault falls anywhere in the 20 ms command cycle.
        time.sleep(rng.uniform(0.2, 0.8))
        log.poll()
        if not fes_on(log):
            raise InvalidRun("FES ended before the fault instant")
        ours = [launch.proc.pid, observer.pid] + list(launch.all_pids().values())
        shm_ours = shm_used_by(ours)
        result["load_avg_1min"] = os.getloadavg()[0]
        if args.fault == "kill":
            t_fault = time.time_ns()
            os.kill(coord, signal.SIGKILL)
            t_cont = None
            time.sleep(args.after_s)
        else:
            t_fault = time.time_ns()
            os.kill(coord, signal.SIGSTOP)
            time.sleep(args.freeze_s)
            t_cont = time.time_ns()
            os.kill(coord, signal.SIGCONT)
            time.sleep(args.after_s)
        log.poll()
        others_alive = {name: pid_alive(pid) for name, pid in launch.all_pids().items() if name != "aan_coordinator"}
        if not all(others_alive.values()):
            raise TestFailure("services died after the fault: %s" %
                              ", ".join(n for n, a in others_alive.items() if not a))
        if args.fault == "kill" and pid_alive(coord):
            raise TestFailure("aan_coordinator (pid %d) still alive after SIGKILL" % coord)
        if args.fault == "sigstop" and not pid_alive(coord):
            raise TestFailure("aan_coordinator (pid %d) died after SIGSTOP/SIGCONT" % coord)
        t_term = time.time_ns()
        result.update(analyse(log, args, t_fault, t_cont, t_term, launch.all_lines()))
        ok = True
    finally:
        teardown(args, result, launch, observer, bed, shm_before, shm_ours)
        if ok and not args.keep and not result.get("failures"):
            shutil.rmtree(tmp, ignore_errors=True)
    return result


def teardown(args, result, launch, observer, bed, shm_before, shm_ours):
    try:
        result["launch_rc"] = launch.stop()
    finally:
        if observer.poll() is None:
            observer.send_signal(signal.SIGTERM)
        try:
            observer.wait(timeout=15)
        except subprocess.TimeoutExpired:
            observer.kill()
            observer.wait()
    time.sleep(0.2)
    left_procs = [p for p in launch.all_pids().values() if pid_alive(p)] + processes_with_arg(bed)
    result["processes_left"] = sorted(set(left_procs))
    # kill -9 cannot release Fast DDS's shared memory. `fastdds shm clean` removes segments and
    # ports whose lock file is unlocked; it misses the ports of the surviving participants that
    # the killed process had open (their owners removed the lock files on exit, the killed
    # writer's reference keeps the port file and its mutex), so those are removed here once no
    # process maps them. Ours: what our processes mapped, and new port files of our domain.
    ports = range(7400 + 250 * result["domain"], 7400 + 250 * (result["domain"] + 1))

    def ours():
        found = []
        for f in os.listdir("/dev/shm"):
            m = re.match(r"^(?:sem\.)?fastrtps_port(\d+)", f)
            if f in shm_ours or (f not in shm_before and m and int(m.group(1)) in ports):
                found.append(f)
        return sorted(found)
    left = ours()
    result["shm_left_by_fault"] = left
    result["shm_cleaned_by_tool"] = 0
    result["shm_removed_zombies"] = 0
    if left:
        subprocess.run(["fastdds", "shm", "clean"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       timeout=60)
        still = ours()
        result["shm_cleaned_by_tool"] = len(left) - len(still)
        in_use = shm_used_by(int(d) for d in os.listdir("/proc") if d.isdigit())
        for f in still:
            if f not in in_use:
                try:
                    os.unlink(os.path.join("/dev/shm", f))
                    result["shm_removed_zombies"] += 1
                except FileNotFoundError:
                    pass
        left = ours()
    result["shm_cleaned"] = bool(result["shm_left_by_fault"])
    result["shm_left"] = left
    # For information only: other processes on this machine may create files meanwhile.
    result["shm_new_anywhere"] = len(set(os.listdir("/dev/shm")) - shm_before)


# --- analysis -----------------------------------------------------------------------------------

def ms(a_ns, b_ns):
    return (b_ns - a_ns) / 1e6


def first(items, pred):
    for x in items:
        if pred(x):
            return x
    return None


def analyse(log, args, t_fault, t_cont, t_term, launch_lines):
    """Figures and findings of one run from the observer's log (all times CLOCK_REALTIME ns)."""
    by_src = lambda topic: sorted(log.of(topic), key=lambda e: e["src_ns"])
    stim_cmd, robot_cmd = by_src("stim_cmd"), by_src("robot_cmd")
    stim_st, robot_st = by_src("stim_status"), by_src("robot_status")
    failures = []
    r = {"fault": args.fault}
    # The coordinator's last command before the fault: for a kill, the last it ever sent; for a
    # freeze, the last stamped before SIGCONT (it cannot write while stopped).
    limit = t_term if t_cont is None else t_cont
    last_stim = [c for c in stim_cmd if c["src_ns"] < limit]
    last_robot = [c for c in robot_cmd if c["src_ns"] < limit]
    if not last_stim or not last_robot:
        raise TestFailure("the observer logged no command from the coordinator")
    last_stim, last_robot = last_stim[-1], last_robot[-1]
    if last_stim["mode"] != "STIM_FES" or max(last_stim["amplitudes"] or [0]) <= 0:
        raise InvalidRun("the coordinator's last command before the fault was not FES (%s)" % last_stim["mode"])
    r["fault_after_last_command_ms"] = ms(last_stim["src_ns"], t_fault)

    # Stimulator: first status after the last command with every channel at 0.
    after = [s for s in stim_st if s["src_ns"] > last_stim["src_ns"] and s["src_ns"] < t_term]
    zero = first(after, lambda s: max(s["outputs"] or [0]) == 0)
    if zero is None:
        failures.append("stimulator output never reached 0 after the fault")
    else:
        r["stim_zero_ms"] = ms(last_stim["src_ns"], zero["src_ns"])
        r["stim_zero_rx_ms"] = ms(last_stim["rx_ns"], zero["rx_ns"])
        r["stim_reason"] = zero["reason"]
        r["stim_applied_last_command"] = zero["last_cmd"] == last_stim["seq"]
        if zero["armed"]:
            failures.append("stimulator status at 0 still armed")
        if r["stim_zero_ms"] > args.bound_ms:
            failures.append("stimulator at 0 %.1f ms after the last command (bound %.0f ms)" %
                            (r["stim_zero_ms"], args.bound_ms))
        # Before 0: the bridge still holds the last command (its timeout has not passed), so no
        # channel may exceed what that command asked for; after 0 nothing may come back on.
        cmd_amp = last_stim["amplitudes"]
        above = [s for s in after if s["src_ns"] < zero["src_ns"] and
                 any(a > (cmd_amp[i] if i < len(cmd_amp) else 0) + 1e-9 for i, a in enumerate(s["outputs"]))]
        back_on = [s for s in after if s["src_ns"] > zero["src_ns"] and (max(s["outputs"] or [0]) > 0 or s["armed"])]
        r["stim_unsafe_statuses"] = len(above) + len(back_on)
        if above:
            failures.append("%d stimulator statuses above the last command's amplitude before switch-off" % len(above))
        if back_on:
            failures.append("%d stimulator statuses non-zero or armed after switch-off (first at +%.1f ms)" %
                            (len(back_on), ms(zero["src_ns"], back_on[0]["src_ns"])))

    # Robot: first status after the last command that holds (HOLD or SAFE) disarmed.
    after_r = [s for s in robot_st if s["src_ns"] > last_robot["src_ns"] and s["src_ns"] < t_term]
    safe = first(after_r, lambda s: s["mode"] in SAFE_ROBOT_MODES and not s["armed"])
    if safe is None:
        failures.append("robot never reported holding disarmed after the fault")
    else:
        r["robot_hold_ms"] = ms(last_robot["src_ns"], safe["src_ns"])
        r["robot_hold_rx_ms"] = ms(last_robot["rx_ns"], safe["rx_ns"])
        r["robot_mode"] = safe["mode"]
        r["robot_reason"] = safe["reason"]
        if r["robot_hold_ms"] > args.bound_ms:
            failures.append("robot holding %.1f ms after the last command (bound %.0f ms)" %
                            (r["robot_hold_ms"], args.bound_ms))
        unsafe = [s for s in after_r if s["src_ns"] > safe["src_ns"] and
                  (s["armed"] or s["mode"] not in SAFE_ROBOT_MODES)]
        r["robot_unsafe_statuses"] = len(unsafe)
        if unsafe:
            failures.append("%d robot statuses armed or moving after it held" % len(unsafe))

    # The observer's own reading of the command stream's liveliness, for comparison.
    lost = [e for e in log.of("event") if e["stream"] == "stim_cmd" and e["kind"] == "liveliness_lost"
            and e["rx_ns"] > last_stim["rx_ns"]]
    r["observer_liveliness_lost_ms"] = ms(last_stim["rx_ns"], lost[0]["rx_ns"]) if lost else None

    # Statuses must keep coming after the fault: a silent bridge proves nothing.
    horizon = (t_cont or t_fault) + int(2.0e9)
    for name, sts in (("stimulator", stim_st), ("robot", robot_st)):
        if not sts or sts[-1]["src_ns"] < horizon:
            failures.append("%s statuses stop before 2 s after the %s" %
                            (name, "fault" if t_cont is None else "SIGCONT"))

    if t_cont is not None:
        # After SIGCONT the coordinator commands again, but without a therapist action (arm): the
        # bridges must stay disarmed and off.
        resumed = [c for c in stim_cmd + robot_cmd if t_cont <= c["src_ns"] < t_term]
        r["commands_after_sigcont"] = len(resumed)
        r["arm_commands_after_sigcont"] = sum(1 for c in resumed if c["arm"])
        r["fes_commands_after_sigcont"] = sum(1 for c in resumed if c["topic"] == "stim_cmd" and
                                              c["mode"] == "STIM_FES" and max(c["amplitudes"] or [0]) > 0)
        # A 1 s freeze equals the participant lease (deploy/dds/profiles.xml), so each peer may
        # drop the coordinator, and Fast DDS 2.9 does not always rediscover it when only one side
        # dropped the other (eProsima/Fast-DDS#155, #457). What each bridge received after
        # SIGCONT is therefore taken from the bridge's own log of refused commands.
        refused = bridge_refusals(launch_lines)
        r["bridge_refusals_after_sigcont"] = {
            "stimulator": sum(1 for seq in refused["stimulator_bridge"] if seq > last_stim["seq"]),
            "robot": sum(1 for seq in refused["robot_bridge"] if seq > last_robot["seq"])}
        r["observer_rematched_coordinator"] = bool(resumed)
        if not resumed and not any(r["bridge_refusals_after_sigcont"].values()):
            failures.append("no sign of the coordinator commanding after SIGCONT (neither the observer nor "
                            "a bridge received a command): nothing to stay disarmed against")
        post_stim = [s for s in stim_st if t_cont <= s["src_ns"] < t_term]
        post_robot = [s for s in robot_st if t_cont <= s["src_ns"] < t_term]
        bad_stim = [s for s in post_stim if s["armed"] or max(s["outputs"] or [0]) > 0]
        bad_robot = [s for s in post_robot if s["armed"] or s["mode"] not in SAFE_ROBOT_MODES]
        r["post_sigcont_stim_statuses"] = len(post_stim)
        r["post_sigcont_robot_statuses"] = len(post_robot)
        r["post_sigcont_span_s"] = min(ms(t_cont, post_stim[-1]["src_ns"]) if post_stim else 0,
                                       ms(t_cont, post_robot[-1]["src_ns"]) if post_robot else 0) / 1000
        r["post_sigcont_rearmed"] = len(bad_stim) + len(bad_robot)
        if r["post_sigcont_span_s"] < 2.0:
            failures.append("statuses after SIGCONT cover only %.2f s (2 s required)" % r["post_sigcont_span_s"])
        if bad_stim:
            failures.append("%d stimulator statuses armed or non-zero after SIGCONT" % len(bad_stim))
        if bad_robot:
            failures.append("%d robot statuses armed or moving after SIGCONT" % len(bad_robot))
        if zero is not None and zero["src_ns"] >= t_cont:
            failures.append("the stimulator switched off only after SIGCONT")
    r["failures"] = failures
    return r


def bridge_refusals(lines):
    """Sequence numbers of the commands each bridge logged as refused (e.g. while disarmed)."""
    out = {"stimulator_bridge": [], "robot_bridge": []}
    for line in lines:
        m = re.match(r"\[(stimulator_bridge|robot_bridge)\]\s.*\bcommand (\d+) (?:refused|rejected): ", line)
        if m:
            out[m.group(1)].append(int(m.group(2)))
    return out


# --- report -------------------------------------------------------------------------------------

def fmt(v, spec="%.1f"):
    return "-" if v is None else spec % v


def print_table(args, results, invalid):
    cols = [("run", "run", "%d"), ("stim→0 ms", "stim_zero_ms", "%.1f"),
            ("(observer)", "stim_zero_rx_ms", "%.1f"), ("robot hold ms", "robot_hold_ms", "%.1f"),
            ("(observer)", "robot_hold_rx_ms", "%.1f"), ("unsafe", None, None), ("load", "load_avg_1min", "%.2f")]
    if args.fault == "sigstop":
        cols.insert(6, ("refused after CONT", "refused_after_sigcont", "%s"))
        cols.insert(7, ("re-armed", "post_sigcont_rearmed", "%d"))
    print()
    print("coordinator %s during FES — time from its last command to the bridge's first safe status"
          % ("SIGKILL" if args.fault == "kill" else "SIGSTOP %.1f s + SIGCONT" % args.freeze_s))
    print("(bridge source timestamps; observer receive times in parentheses, not asserted)")
    widths = [max(len(c[0]), 8) for c in cols]
    print("  ".join(c[0].rjust(w) for c, w in zip(cols, widths)) + "  reasons (stimulator | robot)")
    for r in results:
        if "bridge_refusals_after_sigcont" in r:
            b = r["bridge_refusals_after_sigcont"]
            r["refused_after_sigcont"] = "%d/%d" % (b["stimulator"], b["robot"])
        cells = []
        for (title, key, spec), w in zip(cols, widths):
            if key is None:
                v = "%d" % (r.get("stim_unsafe_statuses", 0) + r.get("robot_unsafe_statuses", 0))
            else:
                v = fmt(r.get(key), spec)
            cells.append(v.rjust(w))
        print("  ".join(cells) + "  %s | %s %s" % (r.get("stim_reason", "-"), r.get("robot_mode", "-"),
                                                  r.get("robot_reason", "-")))
    print()
    for title, key in (("stimulator at 0", "stim_zero_ms"), ("  observer view", "stim_zero_rx_ms"),
                       ("robot holding", "robot_hold_ms"), ("  observer view", "robot_hold_rx_ms")):
        vals = [r[key] for r in results if r.get(key) is not None]
        if vals:
            print("%-17s worst %6.1f ms  p50 %6.1f ms  best %6.1f ms  (n=%d, bound %.0f ms)" %
                  (title, max(vals), statistics.median(vals), min(vals), len(vals), args.bound_ms))
    unsafe = sum(r.get("stim_unsafe_statuses", 0) + r.get("robot_unsafe_statuses", 0) for r in results)
    print("non-zero stimulator output or moving robot after the safe state: %d statuses%s" %
          (unsafe, "" if unsafe else " (none)"))
    if args.fault == "sigstop":
        re_armed = sum(r.get("post_sigcont_rearmed", 0) for r in results)
        exercised = {k: sum(1 for r in results if r["bridge_refusals_after_sigcont"][k] > 0)
                     for k in ("stimulator", "robot")}
        print("after SIGCONT: %d statuses armed or non-zero; shortest span observed %.2f s; commands refused "
              "while disarmed (stimulator/robot) in the 'refused' column; bridges that kept receiving the "
              "resumed coordinator: stimulator in %d of %d runs, robot in %d of %d runs; the observer "
              "rediscovered the coordinator in %d of %d runs" %
              (re_armed, min(r.get("post_sigcont_span_s", 0) for r in results), exercised["stimulator"],
               len(results), exercised["robot"], len(results),
               sum(1 for r in results if r["observer_rematched_coordinator"]), len(results)))
    dirty = [r for r in results if r.get("shm_left_by_fault")]
    print("shared memory: %d of %d runs left Fast DDS files in /dev/shm (%d files; 'fastdds shm clean' "
          "removed %d, the rest were unmapped zombie ports removed by the test); none left at the end: %s" %
          (len(dirty), len(results), sum(len(r["shm_left_by_fault"]) for r in dirty),
           sum(r["shm_cleaned_by_tool"] for r in dirty),
           "yes" if all(not r.get("shm_left") for r in results) else "NO"))
    if invalid:
        print("repeated %d run(s) that could not set up the fault during FES: %s" % (len(invalid), "; ".join(invalid)))


def unexercised(results):
    """Bridges that never received the resumed coordinator's commands in any SIGSTOP run."""
    return [k for k in ("stimulator", "robot") if not any(r["bridge_refusals_after_sigcont"][k] for r in results)]


def main(argv):
    sys.stdout.reconfigure(line_buffering=True)  # progress of long runs, also through a pipe
    args = parse_args(argv)
    seed = args.seed if args.seed is not None else int(time.time())
    rng = random.Random(seed)
    print("fault %s, %d runs, seed %d, bound %.0f ms" % (args.fault, args.runs, seed, args.bound_ms))
    results, invalid, failures = [], [], []
    attempt = 0
    # SIGSTOP: a bridge that dropped the frozen coordinator may never see it again (see
    # analyse()), which proves nothing about staying disarmed; up to k_extra_runs more runs are made
    # until each bridge has refused the resumed coordinator's commands at least once.
    k_extra_runs = 4
    max_attempts = args.runs + max(2, args.runs // 5) + (k_extra_runs if args.fault == "sigstop" else 0)

    def wanted():
        if len(results) < args.runs:
            return True
        return args.fault == "sigstop" and bool(unexercised(results)) and len(results) < args.runs + k_extra_runs

    while wanted() and attempt < max_attempts:
        attempt += 1
        try:
            r = run_once(args, attempt, rng)
        except InvalidRun as e:
            invalid.append(str(e))
            print("run %d: repeated (%s)" % (attempt, e))
            continue
        except TestFailure as e:
            failures.append("run %d: %s" % (attempt, e))
            print("run %d: FAIL: %s" % (attempt, e))
            break
        results.append(r)
        for f in r["failures"]:
            failures.append("run %d: %s (log kept in %s)" % (attempt, f, r["folder"]))
        if r["processes_left"]:
            failures.append("run %d: processes left after the launcher stopped: %s" % (attempt, r["processes_left"]))
        if r["shm_left"]:
            failures.append("run %d: shared-memory files left after cleaning: %s" % (attempt, r["shm_left"]))
        if r["fault"] == "sigstop" and r["shm_cleaned"]:
            print("run %d: note: shared-memory segments were left after a clean stop and cleaned" % attempt)
        print("run %d: stimulator at 0 after %s ms, robot %s after %s ms%s" %
              (attempt, fmt(r.get("stim_zero_ms")), r.get("robot_mode", "-"), fmt(r.get("robot_hold_ms")),
               "" if not r["failures"] else " — " + "; ".join(r["failures"])))
    if args.fault == "sigstop" and results:
        for k in unexercised(results):
            failures.append("in no run did the %s bridge receive the resumed coordinator's commands, so "
                            "staying disarmed against them was not shown" % k)
    if len(results) < args.runs and not failures:
        failures.append("only %d of %d runs could be set up (%d attempts)" % (len(results), args.runs, attempt))
    if results:
        print_table(args, results, invalid)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"fault": args.fault, "seed": seed, "bound_ms": args.bound_ms, "runs": results,
                       "repeated": invalid, "failures": failures}, f, indent=1)
    if failures:
        print("\nFAIL:\n  " + "\n  ".join(failures))
        return 1
    print("\nPASS")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
