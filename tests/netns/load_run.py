#!/usr/bin/env python3
"""Load run (not in CI): several beds and a monitor across network namespaces for minutes, and no
deadline missed on any command stream.

Hosts board, pc and monitor (tests/netns/netns.py). Every bed is a board/pc pair of launchers
(`rehab launch <board_pc copy> --host board|pc --bed B`), all on one DDS domain, kept apart by
their partitions; each runs a long AAN session with the simulated patient cycling through every
support level. Once every bed's session runs, `netns_probe health` on the monitor host watches every
bed for --minutes: its own readers of both command streams (deadline 50 ms, per bed), and every
service's heartbeat (its cumulative deadline-miss count). Passes when, over the window, no deadline
was missed on any command stream (at the monitor, and at either bridge of any bed), no command
sequence number was skipped, and no session faulted. Prints, too, the CPU the machine and each of
our executables used over the window, and what one bed costs.

--single-host runs every bed as deploy/single_host.json in one namespace (the monitor there too);
--insecure then runs it in the unsecured development mode (which cannot cross hosts). And
--security-ab N runs N pairs of single-host runs, DDS Security on and off alternately (each a run
of this script), and prints one bed's CPU both ways, pair by pair.

usage: load_run.py BIN SRC [--beds 4] [--minutes 10] [--json FILE] [--keep]
                           [--single-host [--insecure]] [--security-ab N]
"""
import argparse
import json
import os
import shutil
import sys
import time

from netns import (NetnsError, Network, host_env, host_profiles, last_json, make_cross_host_deployment, new_folder,
                   require_root, start, wait_for)
import rehab_it

PHASE_FAULTED, PHASE_ESTOPPED = 4, 5


# The processes a bed is made of, as their CPU time is counted (by the name of their executable).
COUNTED = ("sensor_gateway", "feature_service", "fuzzy_inference", "aan_coordinator", "robot_bridge",
           "stimulator_bridge", "session_recorder", "plant_simulator", "rehab", "netns_probe")


def cpu_snapshot():
    """(monotonic time, {pid: (executable, utime+stime ticks)}, the machine's /proc/stat cpu line)."""
    procs = {}
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open("/proc/%s/cmdline" % pid, "rb") as f:
                name = os.path.basename(f.read().split(b"\0")[0].decode(errors="replace"))
            if name not in COUNTED:
                continue
            with open("/proc/%s/stat" % pid) as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue  # gone meanwhile
        procs[pid] = (name, int(fields[11]) + int(fields[12]))
    with open("/proc/stat") as f:
        machine = [int(x) for x in f.readline().split()[1:]]
    return time.monotonic(), procs, machine


def cpu_usage(a, b, beds):
    """Cores used between two snapshots: by the machine (user, system, softirq) and by each of our
    executables, summed over the processes alive at both."""
    dt = b[0] - a[0]
    hz = os.sysconf("SC_CLK_TCK")
    per = {}
    for pid, (name, ticks) in b[1].items():
        if pid in a[1] and a[1][pid][0] == name:
            per[name] = per.get(name, 0.0) + (ticks - a[1][pid][1]) / hz / dt
    d = [y - x for x, y in zip(a[2], b[2])]
    total = sum(d) or 1
    cores = os.cpu_count() or 1
    user, system, idle, iowait, softirq = d[0] + d[1], d[2], d[3], d[4], d[6]
    ours = sum(per.values())
    monitor = per.get("netns_probe", 0.0)
    return {"seconds": dt, "cores": cores, "machine_busy_cores": cores * (total - idle - iowait) / total,
            "machine_user_cores": cores * user / total, "machine_system_cores": cores * system / total,
            "machine_softirq_cores": cores * softirq / total, "ours_cores": ours,
            "ours_per_bed_cores": (ours - monitor) / beds,
            "per_executable_cores": dict(sorted(per.items(), key=lambda kv: -kv[1]))}


def print_cpu(c):
    print("CPU over %.0f s (cores of %d): machine busy %.2f (user %.2f, system %.2f, softirq %.2f); our processes "
          "%.2f, %.2f per bed (without the monitor's probe)" % (c["seconds"], c["cores"], c["machine_busy_cores"], c["machine_user_cores"],
                                  c["machine_system_cores"], c["machine_softirq_cores"], c["ours_cores"],
                                  c["ours_per_bed_cores"]))
    print("  by executable: " + ", ".join("%s %.3f" % kv for kv in c["per_executable_cores"].items()))


def window_misses(recording, window_ns):
    """Per service of a bed's recording: the rise of its cumulative deadline-miss count between the
    first and last heartbeat stamped inside the window."""
    if not recording or not os.path.exists(recording):
        return {}
    first, last = {}, {}
    for m in rehab_it.export(recording, "rehab/health/heartbeat"):
        if window_ns[0] <= m["source_timestamp_ns"] <= window_ns[1]:
            first.setdefault(m["service"], m["deadline_misses"])
            last[m["service"]] = m["deadline_misses"]
    return {svc: last[svc] - first[svc] for svc in last}


def main():
    sys.stdout.reconfigure(line_buffering=True)
    require_root("load_run.py")
    p = argparse.ArgumentParser(description="Beds and a monitor across namespaces; no command deadline missed.")
    p.add_argument("bin")
    p.add_argument("src")
    p.add_argument("--beds", type=int, default=4)
    p.add_argument("--minutes", type=float, default=10)
    p.add_argument("--json", metavar="FILE")
    p.add_argument("--single-host", action="store_true", help="every bed as deploy/single_host.json in one namespace")
    p.add_argument("--insecure", action="store_true", help="--single-host without DDS Security (development mode)")
    p.add_argument("--security-ab", type=int, metavar="N", help="N pairs of --single-host runs, secured and not")
    p.add_argument("--keep", action="store_true")
    a = p.parse_args()
    if not 1 <= a.beds <= 8 or not 0.5 <= a.minutes <= 600:
        p.error("--beds in [1, 8], --minutes in [0.5, 600]")
    if a.insecure and not a.single_host:
        p.error("--insecure keeps every participant on one host: give --single-host")
    if a.security_ab:
        return security_ab(a)
    folder = new_folder("load")
    domain = 100 + os.getpid() % 100
    beds = ["load%d_%d" % (os.getpid(), i) for i in range(1, a.beds + 1)]
    # A session longer than the window: repetitions cycle through the four support levels.
    script = ["voluntary", "trigger_then_relax", "relaxed", "weak"] * 10
    session = os.path.join(rehab_it.SRC, "deploy", "sessions", "knee_extension_aan.json")
    dep = make_cross_host_deployment(rehab_it.SRC, folder, script, session, monitor=False, exit_when_finished=False,
                                     repetitions=400)
    d = json.load(open(dep))
    d["session"]["startup_timeout_s"] = 120
    if a.single_host:
        # The same services, configurations and session, all on one host (deploy/single_host.json).
        single = json.load(open(os.path.join(rehab_it.SRC, "deploy", "single_host.json")))
        by_name = {sv["name"]: sv for h in d["hosts"] for sv in h["services"]}
        single["hosts"][0]["services"] = [sv for sv in single["hosts"][0]["services"] if "config" in sv]
        for sv in single["hosts"][0]["services"]:
            sv["config"] = by_name[sv["name"]]["config"]
        single["session"] = d["session"]
        d = single
    json.dump(d, open(dep, "w"), indent=1)
    net = Network(["board", "pc", "monitor"])
    board_host, pc_host, monitor_host = ("pc", "pc", "pc") if a.single_host else ("board", "pc", "monitor")
    extra = ["--insecure"] if a.insecure else []
    outs = {}
    failures = []
    try:
        rehab = os.path.join(rehab_it.BIN, "rehab")
        # DDS Security: every bed's identities and the monitoring station's, issued up front.
        for bed in beds:
            if not a.insecure:
                rehab_it.rehab_security.prepare(rehab_it.BIN, dep, bed, extra=["monitor"])
        # One bed after the other: all of them starting at once overload a small machine.
        for bed in beds:
            if not a.single_host:
                board = outs["board-" + bed] = start(net, "board", [rehab, "launch", dep, "--host", "board", "--domain",
                                                                    str(domain), "--bed", bed], folder, "board-" + bed,
                                                     env=host_env(net, "board"))
                wait_for(lambda: board.saw("started sensor_gateway "), 120, "bed %s's board services" % bed, [board])
            host_args = [] if a.single_host else ["--host", "pc"]
            pc = outs["pc-" + bed] = start(net, pc_host, [rehab, "launch", dep] + host_args + ["--domain", str(domain),
                                                                                          "--bed", bed] + extra,
                                           folder, "pc-" + bed, env=host_env(net, pc_host))
            wait_for(lambda: pc.saw("starting the session"), 180, "bed %s's session to start" % bed, list(outs.values()))
        print("%d beds running across board and pc; watching from the monitor host for %.1f min" % (a.beds, a.minutes))
        t0 = time.time()
        window_ns = [time.time_ns() + 3 * 10**9, None]  # the probe counts from 3 s after its start
        probe_security = ["--insecure"] if a.insecure else ["--identity", "monitor"]
        probe_profiles = [] if a.single_host else ["--dds-profiles", host_profiles(net, "monitor", folder),
                                                   "--dds-profile", "rehab_participant_hosts"]
        health = start(net, monitor_host, [os.path.join(rehab_it.BIN, "netns_probe"), "health", "--domain", str(domain),
                                           "--bed", "monitor"] + probe_profiles + probe_security + [
                                        "--duration", str(a.minutes * 60)], folder, "health")
        # CPU is counted over the window, from the probe's start + 3 s to its end.
        time.sleep(3)
        cpu0 = cpu_snapshot()
        health.proc.wait(timeout=a.minutes * 60 + 120)
        result_cpu = cpu_usage(cpu0, cpu_snapshot(), a.beds)
        window_ns[1] = time.time_ns()
        health.finish()
        result = last_json(health)
        result["wall_s"] = time.time() - t0
        result["load_avg_1min"] = os.getloadavg()[0]
        result["cpu"] = result_cpu
        for name, o in outs.items():
            if o.proc.poll() is not None:
                failures.append("launcher %s exited early (%s)" % (name, o.proc.returncode))
    finally:
        for o in outs.values():
            o.finish()
        net.remove()
    mon = result["monitor"]
    for k, v in mon.items():
        if v:
            failures.append("monitor: %s = %d" % (k, v))
    for bed in beds:
        b = result["beds"].get(bed)
        if not b or not b["stim_commands"] or not b["robot_commands"]:
            failures.append("bed %s: no commands seen by the monitor" % bed)
            continue
        if PHASE_FAULTED in b["phases"] or PHASE_ESTOPPED in b["phases"]:
            failures.append("bed %s: session faulted or E-stopped" % bed)
        # Each service's cumulative deadline-miss count over the window: from the bed's recording
        # (every heartbeat of the bed, recorded on its pc), else from what the monitor received.
        recorded = window_misses(rehab_it.recording_path(outs["pc-" + bed].text()), window_ns)
        counts = {}
        for svc in ("robot_bridge", "stimulator_bridge", "aan_coordinator"):
            s = result["services"].get(bed + "/" + svc)
            if svc in recorded:
                counts[svc] = recorded[svc]
            elif s:
                counts[svc] = s["deadline_misses_at_end"] - s["deadline_misses_at_start"]
            else:
                failures.append("bed %s: no heartbeat of %s in the window (neither recorded nor at the monitor)" %
                                (bed, svc))
                continue
            if counts[svc]:
                failures.append("bed %s: %s counted %d deadline misses during the window" % (bed, svc, counts[svc]))
        result["beds"][bed]["deadline_misses_in_window"] = counts
        print("bed %-16s stim commands %7d  robot commands %7d  deadline misses in the window: %s" %
              (bed, b["stim_commands"], b["robot_commands"],
               ", ".join("%s %s" % (svc, counts.get(svc, "-")) for svc in ("robot_bridge", "stimulator_bridge",
                                                                            "aan_coordinator"))))
    print("monitor readers over the network: stim deadline misses %d, robot %d, sequence gaps stim %d, robot %d; "
          "load average %.2f" % (mon["stim_command_deadline_misses"], mon["robot_command_deadline_misses"],
                                 mon["stim_command_gaps"], mon["robot_command_gaps"], result["load_avg_1min"]))
    print_cpu(result["cpu"])
    if a.json:
        result["failures"] = failures
        with open(a.json, "w") as f:
            json.dump(result, f, indent=1)
    if failures:
        print("FAIL:\n  " + "\n  ".join(failures) + "\n(logs in %s)" % folder)
        return 1
    if not a.keep:
        shutil.rmtree(folder, ignore_errors=True)
    print("PASS")
    return 0


def security_ab(a):
    """N pairs of --single-host runs, DDS Security on and off alternately: one bed's CPU both ways."""
    import statistics
    import subprocess
    import tempfile
    folder = tempfile.mkdtemp(prefix="rehab-load-ab-")
    pairs = []
    for k in range(a.security_ab):
        run = {}
        for insecure in ((False, True) if k % 2 == 0 else (True, False)):
            out = os.path.join(folder, "run%d-%s.json" % (k, "off" if insecure else "on"))
            argv = [sys.executable, os.path.abspath(__file__), a.bin, a.src, "--beds", str(a.beds), "--minutes",
                    str(a.minutes), "--single-host", "--json", out] + (["--insecure"] if insecure else [])
            print("[security A/B %d/%d] %s" % (k + 1, a.security_ab, "off (--insecure)" if insecure else "on"))
            subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            if not os.path.exists(out):
                print("FAIL: run %d (%s) wrote no result" % (k, "off" if insecure else "on"))
                return 1
            run["off" if insecure else "on"] = json.load(open(out))
        pairs.append(run)
    print("one bed's CPU (cores, our processes without the monitor's probe), DDS Security on / off:")
    ratios = []
    for k, r in enumerate(pairs):
        on, off = r["on"]["cpu"]["ours_per_bed_cores"], r["off"]["cpu"]["ours_per_bed_cores"]
        ratios.append(on / off if off else 0)
        print("  pair %d: on %.3f, off %.3f, %.2fx  (failures: on %d, off %d)" % (
            k + 1, on, off, ratios[-1], len(r["on"].get("failures", [])), len(r["off"].get("failures", []))))
    print("  median ratio %.2fx over %d pairs" % (statistics.median(ratios), len(ratios)))
    names = sorted(set(pairs[0]["on"]["cpu"]["per_executable_cores"]) | set(pairs[0]["off"]["cpu"]["per_executable_cores"]))
    print("  by executable (first pair, on / off): " + ", ".join(
        "%s %.3f/%.3f" % (n, pairs[0]["on"]["cpu"]["per_executable_cores"].get(n, 0),
                          pairs[0]["off"]["cpu"]["per_executable_cores"].get(n, 0)) for n in names))
    if a.json:
        json.dump({"pairs": pairs, "ratios": ratios}, open(a.json, "w"), indent=1)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except NetnsError as e:
        print("FAIL: %s" % e)
        sys.exit(1)
