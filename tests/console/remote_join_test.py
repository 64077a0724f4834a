#!/usr/bin/env python3
"""console.remote_join (root): a viewer joining a running session from another host.

Two network namespaces of the test's own (tests/netns/netns.py: veth pairs to a bridge in a third
namespace; nothing of the machine's own network is touched): `clinic` runs the bed (a live simulated
session, deploy/single_host.json) and its console (--role observer, identity observer.<bed>),
bound to the clinic's address; `remote` runs a headless chromium (Debian's, driven by playwright-core
from remote_join.mjs) that reaches the console only over the veth link. The browser logs in as an
observer through the page's form, then loads the page JOINS times during the one session; each
time it measures the page load (navigation start) -> the first EMG point on the page (#emg-points
> 0) and the first sample the page counted (window.rehabConsole.stats, when the page offers it).

Prints the JOINS join times, their p50 and max, and whether all were within the 3 s target. Fails
when a join shows no live data within 10 s, when the page never reaches the bed view, or when the
console or the session stops meanwhile (never on the 3 s target itself).

usage: remote_join_test.py BIN SRC [JOINS]"""
import json
import os
import signal
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "netns"))
import console_session as cs  # noqa: E402
from netns import NetnsError, Network, host_env, require_root  # noqa: E402

JOINS = int(sys.argv[3]) if len(sys.argv) > 3 else 20
TARGET_S = 3.0
LIMIT_S = 10.0
CHROMIUM = "/usr/bin/chromium"


def main():
    sys.stdout.reconfigure(line_buffering=True)
    require_root("console.remote_join")
    cs.require_console()
    if not os.access(CHROMIUM, os.X_OK):
        cs.fail("%s is missing (apt-get install chromium)" % CHROMIUM)
    net = Network(["clinic", "remote"])
    # SIGTERM (ctest's timeout): our processes stop before the namespaces go (finally below).
    signal.signal(signal.SIGTERM, lambda *a: sys.exit(1))
    in_ns = lambda host: ["ip", "netns", "exec", net.hosts[host]["ns"]]
    bed = console = None
    try:
        env = host_env(net, "clinic")
        bed = cs.Bed("join", prefix=in_ns("clinic"), env=env)
        users = os.path.join(bed.folder, "users.json")
        cs.add_user(users, "oscar", "observer", "oscar-pass-1", [bed.bed])
        bed.start()
        console = cs.Console(bed, role="observer", users=users, prefix=in_ns("clinic"),
                             bind=net.address("clinic"), env=env)
        console.wait_ready()
        print(console.ready_line)
        print("clinic %s (bed %s and its console), remote %s (chromium)" %
              (net.address("clinic"), bed.bed, net.address("remote")))
        result_file = os.path.join(bed.folder, "remote_join.json")
        browser_env = dict(os.environ, HOME=bed.folder)
        r = subprocess.run(in_ns("remote") + ["node", os.path.join(HERE, "remote_join.mjs"), console.url, "oscar",
                                              "oscar-pass-1", bed.bed, str(JOINS), str(LIMIT_S), result_file, CHROMIUM],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=JOINS * 30 + 120,
                           cwd=HERE, env=browser_env)
        print(r.stdout.rstrip())
        console_alive = console.proc.poll() is None
        bed_alive = bed.running()
    finally:
        rc_console = console.stop() if console else None
        if bed:
            bed.stop()
        net.remove()
    failures = []
    result = json.load(open(result_file)) if os.path.exists(result_file) else None
    if r.returncode != 0 or result is None:
        failures.append("the browser run failed (exit %d)" % r.returncode)
    if result:
        joins = result["joins"]
        times = [j["emg_ms"] for j in joins if j.get("emg_ms") is not None]
        print("join times (page load -> first EMG point on the page), ms: %s" %
              " ".join("%.0f" % t for t in times))
        firsts = [j["sample_ms"] for j in joins if j.get("sample_ms") is not None]
        if firsts:
            print("page load -> first sample the page counted, ms: %s" % " ".join("%.0f" % t for t in firsts))
        if times:
            print("over %d joins: p50 %.0f ms, max %.0f ms; all within the %.0f s target: %s" %
                  (len(joins), cs.percentile(times, 50), max(times), TARGET_S,
                   "yes" if len(times) == len(joins) and max(times) <= TARGET_S * 1000 else
                   "no (%d of %d above)" % (sum(1 for t in times if t > TARGET_S * 1000) + len(joins) - len(times),
                                            len(joins))))
        if result.get("disturbed"):
            print("%d joins repeated: the browser itself did not answer (its renderer starved on this host)" %
                  len(result["disturbed"]))
        missing = [j for j in joins if j.get("emg_ms") is None]
        for j in missing:
            failures.append("join %d: no live data on the page within %.0f s (%s)" % (j["n"], LIMIT_S, j.get("error")))
        if len(joins) != JOINS:
            failures.append("%d of %d joins ran" % (len(joins), JOINS))
    if not console_alive:
        failures.append("the console exited during the joins")
    if not bed_alive:
        failures.append("the bed's launcher exited during the joins")
    if rc_console != 0:
        failures.append("the console did not exit cleanly on SIGTERM (exit code %s)" % rc_console)
    if failures:
        cs.fail("\n  ".join(failures) + "\n(logs in %s)" % bed.folder)
    print("PASS")


if __name__ == "__main__":
    try:
        main()
    except (cs.Failure, NetnsError) as e:
        cs.fail(str(e))
