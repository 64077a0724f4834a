"""Helpers for the multi-process tests: a deployment of the single-host system written into a
temporary folder with absolute paths, on a DDS domain and bed of its own, and readers of its
recording through the rehab tool."""
import json
import os
import re
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
import rehab_security  # noqa: E402

BIN = os.path.abspath(sys.argv[1])
SRC = os.path.abspath(sys.argv[2])
# Every deployment runs with DDS Security: this test process has an identity store of its own.
SECURITY_STORE = rehab_security.use_test_store()
DEPLOY = os.path.join(SRC, "deploy")
HERE = os.path.join(SRC, "tests", "integration")
REHAB = os.path.join(BIN, "rehab")

EXPECTED_STATE = {"voluntary": "Vol", "trigger_then_relax": "FES Trig", "relaxed": "FES Auto",
                  "weak": "FES & Mech"}
STATE_NAMES = {"AAN_VOL": "Vol", "AAN_FES_TRIG": "FES Trig", "AAN_FES_AUTO": "FES Auto",
               "AAN_FES_MECH": "FES & Mech"}


def fail(msg):
    print("FAIL: " + msg)
    sys.exit(1)


def make_deployment(script, session_file=None, tag=""):
    """Writes a deployment of every service into a new temporary folder; returns (folder, file)."""
    tmp = tempfile.mkdtemp(prefix="rehab-it%s-" % tag)
    sim = json.load(open(os.path.join(DEPLOY, "sim/knee_extension_patient.json")))
    sim["script"] = script
    json.dump(sim, open(os.path.join(tmp, "sim.json"), "w"))
    coord = json.load(open(os.path.join(DEPLOY, "coordinator/main.json")))
    coord["session"] = session_file or os.path.join(HERE, "short_session.json")
    coord["checkpoint_dir"] = tmp
    json.dump(coord, open(os.path.join(tmp, "coordinator.json"), "w"))
    rec = json.load(open(os.path.join(DEPLOY, "recorder/all_topics.json")))
    rec["output_dir"] = tmp
    rec["metadata_files"] = [coord["session"]]
    json.dump(rec, open(os.path.join(tmp, "recorder.json"), "w"))
    dep = json.load(open(os.path.join(DEPLOY, "single_host.json")))
    # The bedside console (a command, no config of its own) is the console tests' subject.
    dep["hosts"][0]["services"] = [s for s in dep["hosts"][0]["services"] if "config" in s]
    local = {"plant_simulator": "sim.json", "aan_coordinator": "coordinator.json",
             "session_recorder": "recorder.json"}
    for s in dep["hosts"][0]["services"]:
        s["config"] = os.path.join(tmp, local[s["name"]]) if s["name"] in local else \
            os.path.join(DEPLOY, s["config"])
    dep_file = os.path.join(tmp, "deployment.json")
    json.dump(dep, open(dep_file, "w"), indent=1)
    return tmp, dep_file


def unique_domain_and_bed(offset=0):
    pid = os.getpid()
    return 100 + (pid + offset) % 100, "it%d_%d" % (pid, offset)


def recording_path(output):
    m = re.search(r"Session recording: (\S+)", output)
    return m.group(1) if m else None


def channel_schemas(recording):
    """topic -> (message count, schema name) from `rehab record info`."""
    info = subprocess.run([REHAB, "record", "info", recording], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True)
    if info.returncode != 0:
        fail("rehab record info failed: " + info.stdout + info.stderr)
    # One channel per writer of a topic (the recorder attributes every sample): summed per topic.
    out = {}
    for m in re.finditer(r"^\s+\[\d+\] (\S+)\s+(\d+) msgs\s+\S+ / (\S+)", info.stdout, re.M):
        n, _ = out.get(m.group(1), (0, None))
        out[m.group(1)] = (n + int(m.group(2)), m.group(3))
    return out


def independent_reader(recording, bed, folder):
    """Decodes every message of every channel with @mcap/core + @foxglove/omgidl-serialization
    (tests/unit/mcap/js/verify.mjs) and checks counts, schema names and the session metadata."""
    channels = {t: {"count": n, "schema": s, "samples": []}
                for t, (n, s) in channel_schemas(recording).items() if n > 0}
    spec = {"files": [{"path": recording, "complete": True, "channels": channels,
                       "metadata": {"session": {"bed": bed}}}]}
    expected = os.path.join(folder, "expected.json")
    json.dump(spec, open(expected, "w"))
    out = subprocess.run(["node", os.path.join(SRC, "tests/unit/mcap/js/verify.mjs"), expected],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if out.returncode != 0:
        fail("independent MCAP reader: " + out.stdout[-2000:])
    return out.stdout.strip().splitlines()[-1]


def channel_counts(recording):
    info = subprocess.run([REHAB, "record", "info", recording], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True)
    if info.returncode != 0:
        fail("rehab record info failed: " + info.stdout + info.stderr)
    counts = {}
    for m in re.finditer(r"^\s+\[\d+\] (\S+)\s+(\d+) msgs", info.stdout, re.M):
        counts[m.group(1)] = counts.get(m.group(1), 0) + int(m.group(2))
    return counts


def writers(recording):
    """topic -> [(writer GUID, announced identity, messages)], from the channels' metadata."""
    info = subprocess.run([REHAB, "record", "info", recording], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True)
    if info.returncode != 0:
        fail("rehab record info failed: " + info.stdout + info.stderr)
    out = {}
    for m in re.finditer(r"^\s+\[\d+\] (\S+)\s+(\d+) msgs\s+\S+ / \S+(?:  writer (\S+)(?: \((\S+)\))?)?$",
                         info.stdout, re.M):
        out.setdefault(m.group(1), []).append((m.group(3), m.group(4) or "", int(m.group(2))))
    return out


def export_records(recording, topic):
    """Every record of `topic`: times, sequence, "writer" (the GUID the recorder attributes it to),
    "writer_identity" and the "message"."""
    out = subprocess.run([REHAB, "export", recording, "--topic", topic, "--json", "--quiet"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if out.returncode != 0:
        fail("rehab export %s failed: %s" % (topic, out.stderr))
    return json.loads(out.stdout)


def export(recording, topic):
    return [r["message"] for r in export_records(recording, topic)]


def final_states(recording):
    return {o["repetition"]: STATE_NAMES.get(str(o["final_state"]), str(o["final_state"]))
            for o in export(recording, "rehab/session/outcome")}


def check_final_states(recording, script):
    finals = final_states(recording)
    for i, behaviour in enumerate(script, start=1):
        got = finals.get(i)
        if got != EXPECTED_STATE[behaviour]:
            fail("repetition %d (%s): final state %s, expected %s" % (i, behaviour, got,
                                                                     EXPECTED_STATE[behaviour]))
        print("ok: repetition %d %-18s -> %s" % (i, behaviour, got))


# A loop period longer than the bridges' 50 ms command deadline: the process was stalled long
# enough to miss it on its own (a bridge stalled 55 ms wakes to "no command for 50 ms").
STALL_MS = 50.0


def host_stall_ms(recording):
    """The longest loop period any process of a recording reported in its heartbeats: evidence that
    the shared host stalled (STALL_MS or more: late enough to miss a 50 ms deadline, and the
    watchdog then rightly faults the session)."""
    if not recording or not os.path.exists(recording):
        return 0.0
    return max((m["loop_period_max_ms"] for m in export(recording, "rehab/health/heartbeat")), default=0.0)


def shm_files():
    return set(os.listdir("/dev/shm"))


def shm_in_use():
    """/dev/shm names some live process has open or mapped (other DDS users of this machine)."""
    used = set()
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open("/proc/%s/maps" % pid) as f:
                for line in f:
                    if "/dev/shm/" in line:
                        used.add(line.split("/dev/shm/")[1].split()[0])
            for fd in os.listdir("/proc/%s/fd" % pid):
                target = os.readlink("/proc/%s/fd/%s" % (pid, fd))
                if target.startswith("/dev/shm/"):
                    used.add(target[len("/dev/shm/"):])
        except (FileNotFoundError, PermissionError, ProcessLookupError):
            continue
    return used


def shm_left_behind(before):
    """New /dev/shm files that no live process uses: left by our processes."""
    new = shm_files() - before
    if not new:
        return set()
    used = shm_in_use()
    # Fast DDS names a port's semaphore "sem.<port>_mutex"; it belongs to the port's segment.
    return {n for n in new if n not in used and n.replace("sem.", "").replace("_mutex", "") not in used}


def assert_no_shm_left(before):
    left = shm_left_behind(before)
    if left:
        fail("shared-memory files left behind: %s" % sorted(left))


def pid_alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is gone for our purposes only once reaped; check its state.
    try:
        with open("/proc/%d/stat" % pid) as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def stop_observer(proc, folder=None, timeout_s=15):
    """Stops a fault_observer (SIGTERM, then SIGKILL after `timeout_s`). The observer's log is
    already complete when it is asked to stop, so an observer slow to tear its participant down does
    not change what a test measured: such an observer is killed, and, so the hang can be studied,
    every thread's stack goes to `folder`/observer-stack.txt and the blocked frames are printed.
    Returns True when it exited by itself."""
    if proc.poll() is None:
        proc.terminate()
    try:
        proc.wait(timeout=timeout_s)
        return True
    except subprocess.TimeoutExpired:
        pass
    stack = ""
    try:
        r = subprocess.run(["gdb", "-p", str(proc.pid), "-batch", "-nx", "-ex", "thread apply all bt 12"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=60)
        stack = r.stdout
    except (OSError, subprocess.TimeoutExpired) as e:
        stack = "no stack: %s" % e
    if folder:
        with open(os.path.join(folder, "observer-stack.txt"), "w") as f:
            f.write(stack)
    frames = [l for l in stack.splitlines() if l.startswith("#") and ("rehab" in l or "eprosima" in l)][:8]
    print("note: the observer had not exited %d s after SIGTERM; killed (its log was complete). Frames:\n  %s" %
          (timeout_s, "\n  ".join(frames) or "(none)"), flush=True)
    proc.kill()
    proc.wait()
    return False
