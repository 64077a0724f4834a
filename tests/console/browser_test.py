#!/usr/bin/env python3
"""The therapist console in a real browser (Debian's chromium, headless, driven by playwright-core
from browser_test.mjs) against a live simulated session of a bed of its own:

  1. a therapist logs in; the page shows live data (EMG points arrive, the phase, AAN state and
     repetition change as the session advances); screenshots are saved;
  2. the E-stop button: click -> the page's receipt of a rehab/stim/status sample with every
     channel at 0 and a rehab/robot/status in ROBOT_SAFE, both stamped after the click; p50/p99
     over N clicks (between clicks: release, reset and resume through the page's controls);
     printed against the 100 ms target, never failed on time (failed only when a click does not
     reach the safe state within 3 s);
  3. a pain threshold set on the page is accepted by the coordinator, SessionState.pain_threshold
     follows, and the recording holds the SessionControl with issuer "console:<user>..." and the
     coordinator's accepted answer to it;
  4. an observer logs in: no controls and no command buttons in the DOM, and a command (and an
     emergency stop) forged on its own connection is refused by the console; the pain threshold
     does not change and the recording holds nothing the observer sent.

A session that faults on a stalled host (the watchdog) is reset and resumed from the page, and
tolerated only with the stall in its recording's heartbeats; a launch that cannot start its session
on a stalled host is started again (at most 3 launches).

usage: browser_test.py BIN SRC [--clicks N]
Artefacts (screenshots, logs, browser_result.json) go to BIN/../tests/console/browser_test/."""
import json
import os
import re
import secrets
import shutil
import signal
import subprocess
import sys
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "integration"))
import rehab_it as it  # noqa: E402  (BIN and SRC from argv[1], argv[2]; the test's identity store)

CONSOLE = os.path.join(it.BIN, "console")
CHROMIUM = "/usr/bin/chromium"
CLICKS = 22
for i, a in enumerate(sys.argv):
    if a == "--clicks" and i + 1 < len(sys.argv):
        CLICKS = int(sys.argv[i + 1])
OUT = os.path.join(os.path.dirname(it.BIN), "tests", "console", "browser_test")
THERAPIST, OBSERVER = "alice", "bob"


class Output:
    """A process's stdout+stderr, read line by line by a thread, written to a log file, optionally
    echoed."""

    def __init__(self, proc, log_path, echo=False):
        self.proc, self.lines, self.echo = proc, [], echo
        self.lock = threading.Condition()
        self.log = open(log_path, "w")
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        for line in self.proc.stdout:
            self.log.write(line)
            self.log.flush()
            if self.echo:
                sys.stdout.write(line)
                sys.stdout.flush()
            with self.lock:
                self.lines.append(line.rstrip("\n"))
                self.lock.notify_all()
        with self.lock:
            self.lock.notify_all()

    def text(self):
        with self.lock:
            return "\n".join(self.lines)

    def tail(self, n=25):
        with self.lock:
            return "\n".join(self.lines[-n:])

    def wait_for(self, pattern, timeout_s, what, on_exit=None):
        """The first match of `pattern`; fails the test on a timeout, and when the process exits
        first (or calls `on_exit()` then, when given, and returns None)."""
        rx = re.compile(pattern)
        end = time.monotonic() + timeout_s
        seen = 0
        with self.lock:
            while True:
                for line in self.lines[seen:]:
                    m = rx.search(line)
                    if m:
                        return m
                seen = len(self.lines)
                if self.proc.poll() is not None and not self.thread.is_alive():
                    if on_exit:
                        return on_exit()
                    it.fail("%s exited (%s) while waiting for %s; last output:\n%s" %
                            (os.path.basename(self.proc.args[0]), self.proc.returncode, what, self.tail()))
                left = end - time.monotonic()
                if left <= 0:
                    it.fail("timed out after %.0f s waiting for %s; last output:\n%s" % (timeout_s, what, self.tail()))
                self.lock.wait(min(left, 0.2))

    def close(self):
        self.thread.join(timeout=5)
        self.log.close()


def stop(proc, sig, timeout, group=False):
    """Signals one process we started (or its own process group) and waits; SIGKILL after `timeout`."""
    if proc is None:
        return None
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, sig) if group else proc.send_signal(sig)
        except ProcessLookupError:
            pass
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            print("note: %s did not stop within %d s; SIGKILL" % (os.path.basename(proc.args[0]), timeout))
            try:
                os.killpg(proc.pid, signal.SIGKILL) if group else proc.kill()
            except ProcessLookupError:
                pass
            proc.wait()
    return proc.returncode


def processes_with_arg(text):
    """Live pids whose command line holds `text` (our unique bed id) as one argument."""
    found = []
    for d in filter(str.isdigit, os.listdir("/proc")):
        if int(d) == os.getpid():
            continue
        try:
            with open("/proc/%s/cmdline" % d, "rb") as f:
                args = f.read().split(b"\0")
        except OSError:
            continue
        if text.encode() in args and it.pid_alive(int(d)):
            found.append(int(d))
    return found


def make_bed():
    """The single-host deployment with a hybrid session (pain supervision, so the pain threshold is
    a command the coordinator takes) long enough for every E-stop cycle: 200 repetitions, no
    calibration, t_T 2 s; a `relaxed` patient, so every repetition goes Vol -> FES Auto (the
    stimulator is on when most E-stops come); the launcher neither stops on an E-stop nor at the end."""
    session = json.load(open(os.path.join(it.DEPLOY, "sessions", "main_hybrid.json")))
    session["name"] = "console browser test: hybrid, relaxed patient, long"
    session["repetitions"] = 200
    session["calibration"]["enabled"] = False
    session["aan"]["wait_limit_s"] = 2.0
    session["robot"]["rest_s"] = 0.5
    session["exercise"]["path"].update({"assist_speed_m_s": 0.08, "return_speed_m_s": 0.12})
    tmp, dep_file = it.make_deployment(["relaxed"], tag="-console-browser")
    session_file = os.path.join(tmp, "session.json")
    json.dump(session, open(session_file, "w"), indent=1)
    for name, key in (("coordinator.json", "session"), ("recorder.json", "metadata_files")):
        path = os.path.join(tmp, name)
        cfg = json.load(open(path))
        cfg[key] = session_file if key == "session" else [session_file]
        json.dump(cfg, open(path, "w"))
    dep = json.load(open(dep_file))
    dep["session"]["exit_when_finished"] = False  # an E-stop must not end the launch
    dep["session"]["startup_timeout_s"] = 120
    json.dump(dep, open(dep_file, "w"), indent=1)
    return tmp, dep_file, session


def add_user(users, name, role, password, bed):
    r = subprocess.run([CONSOLE, "--add-user", users, name, "--role", role, "--beds", bed], input=password + "\n",
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=60)
    if r.returncode != 0:
        it.fail("console --add-user %s --role %s failed (exit %d): %s" % (name, role, r.returncode, r.stdout))
    print("ok: console --add-user %s --role %s" % (name, role))


def check_audit(path, result):
    """The console's audit file: the therapist's threshold change with the coordinator's answer, and
    the observer's forged command and emergency stop with the console's refusal, by user and role."""
    failures = []
    try:
        lines = open(path).read().splitlines()
        records = [json.loads(l) for l in lines]
    except (OSError, ValueError) as e:
        return ["audit file %s: %s" % (path, e)]

    def find(user, event, rid, **want):
        for r in records:
            if r.get("user") == user and r.get("event") == event and r.get("id") == rid and \
                    all(r.get(k) == v for k, v in want.items()):
                return r
        return None

    checks = []
    pain = result.get("pain") or {}
    if pain.get("sent"):
        rid = pain["sent"]["id"]
        checks.append(("the therapist's set_pain_threshold request", find(THERAPIST, "request", rid, role="therapist",
                                                                       command="set_pain_threshold", value=pain["sent"]["value"])))
        checks.append(("its answer accepted by the coordinator", find(THERAPIST, "answer", rid, accepted=True, by="coordinator",
                                                                           command="set_pain_threshold")))
    obs = result.get("observer") or {}
    for what, key, command in (("forged set_pain_threshold", "answer", "set_pain_threshold"), ("forged estop", "estop_answer", "estop")):
        a = obs.get(key)
        if not a:
            continue
        checks.append(("the observer's %s request" % what, find(OBSERVER, "request", a["id"], role="observer", command=command)))
        checks.append(("its refusal by the console", find(OBSERVER, "answer", a["id"], role="observer", accepted=False,
                                                                         by="console", command=command)))
    if not checks:
        return ["audit file: nothing to check (the page's steps did not run)"]
    for what, r in checks:
        if r is None:
            failures.append("audit file %s: no record of %s (%d records)" % (path, what, len(records)))
        else:
            print("ok: audit file: %s: %s" % (what, json.dumps(r, sort_keys=True)[:300]))
    return failures


def check_recording(recording, bed, result, therapist_identity):
    """The session's audit trail in the recording: who changed the pain threshold, the coordinator's
    answer, the threshold in force, and nothing of the observer's."""
    failures = []
    pain = result.get("pain") or {}
    controls = it.export_records(recording, "rehab/session/control")
    mine = [r for r in controls if "console:%s" % THERAPIST in r["message"]["issuer"]]
    observers = [r for r in controls if "console:%s" % OBSERVER in r["message"]["issuer"]]
    print("ok: recording: %d SessionControl samples, %d with issuer console:%s (%s)" %
          (len(controls), len(mine), THERAPIST,
           ", ".join(sorted({str(r["message"]["command"]) for r in mine})) or "none"))
    if observers:
        failures.append("the recording holds %d SessionControl samples with issuer console:%s (an observer): %s" %
                        (len(observers), OBSERVER, observers[0]["message"]))
    else:
        print("ok: recording: no SessionControl of the observer (console:%s)" % OBSERVER)
    new = pain.get("new")
    if new is None:
        failures.append("no pain threshold was set from the page (part 3 failed earlier): nothing to look for")
        return failures
    sets = [r for r in mine if r["message"]["command"] == "CMD_SET_PAIN_THRESHOLD"
            and abs(r["message"]["value"] - new) < 1e-9]
    if not sets:
        failures.append("no SessionControl CMD_SET_PAIN_THRESHOLD value %g with issuer console:%s in the recording "
                        "(issuers of every control: %s)" % (new, THERAPIST, sorted({r["message"]["issuer"] for r in controls})))
        return failures
    c = sets[0]
    print("ok: recording: SessionControl CMD_SET_PAIN_THRESHOLD %g, issuer '%s', writer identity '%s'" %
          (new, c["message"]["issuer"], c.get("writer_identity", "")))
    if c.get("writer_identity") != therapist_identity:
        failures.append("the console's SessionControl was written by identity '%s', expected '%s'" %
                        (c.get("writer_identity"), therapist_identity))
    participant = (c.get("writer") or "").split(".")[0]
    events = it.export(recording, "rehab/session/events")
    answers = [e for e in events if e["kind"] == "EVENT_COMMAND" and e["command"] == "CMD_SET_PAIN_THRESHOLD"
               and e["command_sequence"] == c["message"]["sequence_number"]
               and e["command_participant"] == participant]
    if not answers:
        failures.append("no EVENT_COMMAND answer of the coordinator to the console's set_pain_threshold (sequence %d, "
                        "participant %s) in the recording" % (c["message"]["sequence_number"], participant))
    elif answers[0]["verdict"] != "VERDICT_ACCEPTED":
        failures.append("the coordinator's answer in the recording: %s '%s'" % (answers[0]["verdict"], answers[0]["text"]))
    else:
        print("ok: recording: the coordinator's answer %s '%s' (command_participant %s = the console's writer)" %
              (answers[0]["verdict"], answers[0]["text"], participant))
    states = it.export(recording, "rehab/session/state")
    t_set = c["message"]["source_timestamp_ns"]
    before = [s["pain_threshold"] for s in states if s["source_timestamp_ns"] < t_set]
    after = [s["pain_threshold"] for s in states if s["source_timestamp_ns"] > t_set]
    if not before or abs(before[-1] - pain["old"]) > 1e-9:
        failures.append("recording: pain_threshold in force before the change %s, expected %g" %
                        (before[-1] if before else None, pain["old"]))
    if not any(abs(v - new) < 1e-9 for v in after):
        failures.append("recording: no SessionState with pain_threshold %g after the change (values: %s)" %
                        (new, sorted(set(after))))
    else:
        print("ok: recording: SessionState.pain_threshold %g -> %g in force" % (before[-1], new))
    forged = (result.get("observer") or {}).get("forged_value")
    if forged is not None and any(abs(s["pain_threshold"] - forged) < 1e-9 for s in states):
        failures.append("recording: a SessionState holds the observer's forged pain threshold %g" % forged)
    elif forged is not None:
        print("ok: recording: no SessionState with the observer's forged pain threshold %g" % forged)
    # The console's own (the coordinator repeats a station's stop on its writer, "latched for ...").
    stops = [r for r in it.export_records(recording, "rehab/safety/estop")
             if r["message"]["engaged"] and r["message"]["issuer"].startswith("console:%s" % THERAPIST)]
    foreign = [r for r in stops if r.get("writer_identity") != therapist_identity]
    if foreign:
        failures.append("recording: EmergencyStop samples of console:%s written by identity '%s', expected '%s'" %
                        (THERAPIST, foreign[0].get("writer_identity"), therapist_identity))
    expected = len((result.get("estop") or {}).get("clicks", [])) + len((result.get("estop") or {}).get("keys", []))
    if len(stops) < expected:
        failures.append("recording: %d EmergencyStop samples engaged by console:%s, the page sent %d" %
                        (len(stops), THERAPIST, expected))
    else:
        print("ok: recording: %d EmergencyStop samples engaged by console:%s (issuer '%s', identity '%s')" %
              (len(stops), THERAPIST, stops[0]["message"]["issuer"] if stops else "", stops[0].get("writer_identity", "")
               if stops else ""))
    # Where a click's time goes: the page's click -> the console's EmergencyStop (its own stamp)
    # -> the bridges' statuses (their stamps), for information.
    clicks = (result.get("estop") or {}).get("clicks", [])
    written = sorted(r["message"]["source_timestamp_ns"] / 1e6 for r in stops)
    split = []
    for f in clicks:
        w = next((t for t in written if t >= f.get("click_wall_ms", 0)), None)
        if w is not None and w - f["click_wall_ms"] < 3000:
            split.append((w - f["click_wall_ms"], max(f["stim_stamp_ms"], f["robot_stamp_ms"]) - (w - f["click_wall_ms"])))
    if split:
        a = sorted(x[0] for x in split)
        b = sorted(x[1] for x in split)
        print("ok: E-stop clicks, from the recording (n=%d): click -> the console's EmergencyStop stamp p50 %.1f ms (max %.1f), "
              "-> both bridges' safe statuses stamped p50 %.1f ms later (max %.1f)" %
              (len(split), a[len(a) // 2], a[-1], b[len(b) // 2], b[-1]))
    return failures


def main():
    if not os.access(CONSOLE, os.X_OK):
        it.fail("%s is missing (build the console)" % CONSOLE)
    if not os.access(CHROMIUM, os.X_OK):
        it.fail("%s is missing (apt-get install chromium)" % CHROMIUM)
    if not os.path.isdir(os.path.join(HERE, "node_modules", "playwright-core")):
        it.fail("tests/console/node_modules/playwright-core is missing (npm ci in tests/console)")
    shutil.rmtree(OUT, ignore_errors=True)
    os.makedirs(OUT)
    print("artefacts: %s" % OUT)

    shm_before = it.shm_files()
    launch = console = node = None
    outs = []
    failures = []
    result = {}
    recording = None
    beds = []
    aborted = False

    def on_signal(signum, _frame):
        raise KeyboardInterrupt("signal %d" % signum)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        # The session of a bed of its own. A launch that does not get its services healthy while the
        # shared host stalls (its recording's heartbeats report a loop period of it.STALL_MS or more)
        # is started again, at most 3 launches, as the integration tests do.
        for attempt in range(1, 4):
            tmp, dep_file, session = make_bed()
            domain, _ = it.unique_domain_and_bed(7 + 10 * attempt)
            bed = "console%d_%d" % (os.getpid(), attempt)
            beds.append(bed)
            # Every identity of the bed: the launcher's autostart needs therapist.<bed>, which the
            # console (--role therapist) uses too; observer.<bed> is not one of a deployment's.
            store = it.rehab_security.prepare(it.BIN, dep_file, bed, extra=["observer." + bed])
            listed = it.rehab_security.rehab(it.BIN, "security", "list", "--dir", store)
            for ident in ("therapist." + bed, "observer." + bed):
                if ident not in listed:
                    it.fail("identity %s missing from the store %s:\n%s" % (ident, store, listed))
            print("ok: identities therapist.%s and observer.%s in the test's store" % (bed, bed))
            launch = subprocess.Popen([it.REHAB, "launch", dep_file, "--domain", str(domain), "--bed", bed],
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
                                      start_new_session=True)
            lout = Output(launch, os.path.join(OUT, "launch.log"))
            outs.append(lout)
            if lout.wait_for(r"starting the session", 180, "the session to start (rehab launch)",
                             on_exit=lambda: None):
                break
            lout.close()
            stall = it.host_stall_ms(it.recording_path(lout.text()))
            reasons = [l for l in lout.text().splitlines() if "not healthy" in l or "rejected" in l][-2:]
            if stall >= it.STALL_MS and attempt < 3:
                print("note: launch %d did not start its session while the host stalled (a loop period of %.0f ms): "
                      "%s; starting again" % (attempt, stall, " / ".join(reasons)))
                os.rename(os.path.join(OUT, "launch.log"), os.path.join(OUT, "launch_%d.log" % attempt))
                continue
            it.fail("the session did not start (rehab launch exit %s, longest loop period %.0f ms):\n%s" %
                    (launch.returncode, stall, lout.tail()))
        print("ok: the session of bed %s (domain %d) started" % (bed, domain))

        users = os.path.join(tmp, "users.json")
        passwords = {THERAPIST: secrets.token_urlsafe(12), OBSERVER: secrets.token_urlsafe(12)}
        add_user(users, THERAPIST, "therapist", passwords[THERAPIST], bed)
        add_user(users, OBSERVER, "observer", passwords[OBSERVER], bed)
        audit_file = os.path.join(OUT, "console_audit.jsonl")
        if os.path.exists(audit_file):
            os.unlink(audit_file)
        console = subprocess.Popen([CONSOLE, "--bed", bed, "--domain", str(domain), "--security", store,
                                    "--role", "therapist", "--users", users, "--port", "0", "--audit", audit_file],
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
                                   start_new_session=True)
        cout = Output(console, os.path.join(OUT, "console.log"))
        outs.append(cout)
        m = cout.wait_for(r"console: listening on (http://127\.0\.0\.1:(\d+)/) \(bed ([^,\s]+), role ([a-z]+)", 60,
                          "the console's ready line")
        url = m.group(1)
        if m.group(3) != bed or m.group(4) != "therapist":
            failures.append("the console's ready line names bed %s role %s, expected %s therapist" %
                            (m.group(3), m.group(4), bed))
        print("ok: %s" % m.group(0))

        env = dict(os.environ)
        env["REHAB_CONSOLE_THERAPIST_PASSWORD"] = passwords[THERAPIST]
        env["REHAB_CONSOLE_OBSERVER_PASSWORD"] = passwords[OBSERVER]
        node = subprocess.Popen(["node", os.path.join(HERE, "browser_test.mjs"), "--url", url, "--bed", bed,
                                 "--therapist", THERAPIST, "--observer", OBSERVER, "--out", OUT,
                                 "--clicks", str(CLICKS), "--repetitions", str(session["repetitions"]),
                                 "--chromium", CHROMIUM],
                                cwd=HERE, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                bufsize=1, start_new_session=True)
        nout = Output(node, os.path.join(OUT, "browser.log"), echo=True)
        outs.append(nout)
        try:
            node.wait(timeout=600)
        except subprocess.TimeoutExpired:
            failures.append("the browser test did not end within 600 s")
            stop(node, signal.SIGTERM, 10, group=True)
        nout.close()
        result_file = os.path.join(OUT, "browser_result.json")
        if os.path.exists(result_file):
            result = json.load(open(result_file))
        if node.returncode != 0:
            failures.append("browser_test.mjs exited %s: %s" % (node.returncode,
                            "; ".join(result.get("failures", [])) or nout.tail(5)))
        if launch.poll() is not None:
            failures.append("rehab launch exited (%s) during the test:\n%s" % (launch.returncode, lout.tail()))
    except KeyboardInterrupt as e:
        failures.append("interrupted (%s)" % e)
        aborted = True
    except SystemExit:  # it.fail() printed why
        failures.append("stopped at the failure above")
        aborted = True
    finally:
        stop(node, signal.SIGTERM, 10, group=True)
        if console is not None:
            rc = stop(console, signal.SIGTERM, 30)
            if rc not in (0, None, -signal.SIGTERM):
                failures.append("the console exited %s on SIGTERM" % rc)
        stop(launch, signal.SIGINT, 120, group=True)
        for o in outs:
            o.close()
        time.sleep(0.3)
        left = [p for b in beds for p in processes_with_arg(b)]
        if left:
            failures.append("processes of bed %s still running: %s" % (beds[-1], left))
            for p in left:
                try:
                    os.kill(p, signal.SIGKILL)
                except ProcessLookupError:
                    pass
    if aborted:
        for f in failures:
            print("FAIL: " + f)
        sys.exit(1)
    if launch is not None:
        recording = it.recording_path(open(os.path.join(OUT, "launch.log")).read())
    if not recording:
        failures.append("the launcher named no recording")
    else:
        print("recording: %s" % recording)
        failures += check_recording(recording, bed, result, "therapist." + bed)
        failures += check_audit(audit_file, result)
        faults = result.get("faults") or []
        if faults:
            stall = it.host_stall_ms(recording)
            if stall < it.STALL_MS:
                why = ["%s: %s" % (e["source"], e["reason"] if "reason" in e else e.get("text", ""))
                       for e in it.export(recording, "rehab/safety/events")
                       if e["source"] == "aan_coordinator" and e["kind"] not in ("SAFETY_EMERGENCY_STOP", "SAFETY_CLEARED")]
                failures.append("the session faulted %d times without a host stall in its heartbeats (longest loop "
                                "period %.0f ms); the coordinator's safety events: %s" % (len(faults), stall, why[:5]))
            else:
                print("note: the session faulted %d times during host stalls (a loop period of %.0f ms); the page's "
                      "reset and resume continued it: %s" % (len(faults), stall, faults))
    left = it.shm_left_behind(shm_before)
    if left:
        failures.append("shared-memory files left behind: %s" % sorted(left))
    else:
        print("ok: every process stopped, no shared-memory file left behind")
    e = result.get("estop") or {}
    if e.get("summary"):
        print(e["summary"])
    for s in result.get("screenshots", []):
        print("screenshot: %s" % s)
    if failures:
        for f in failures:
            print("FAIL: " + f)
        sys.exit(1)
    print("PASS")


if __name__ == "__main__":
    main()
