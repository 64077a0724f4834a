#!/usr/bin/env python3
"""Benchmark of the therapist console (not a ctest test): what the console costs beside the bed it
shows, and how late its frames are.

A live simulated session (deploy/single_host.json, DDS Security, a domain and bed of its own; the
same fixture as tests/console) and its console; then, one window after the other, 0 viewers (the
console idle), and each count of --viewers (default 1 and 10) of /ws watching the bed
(viewers.mjs: one node process holding every connection). Over each window of --seconds:

  console CPU     utime+stime of the console process (/proc/PID/stat), in cores;
  bed CPU         the same, summed over every service process of the bed (the launcher's
                  "started NAME (pid N)"), measured over the same window: the baseline;
  ratio           console / bed (target: below 0.25 with 10 viewers);
  console latency DDS sample received -> its WebSocket frame written, p50/p99: the console's own
                  measurement (GET /api/stats, over its last 4096 frames);
  end to end      a robot status's source_timestamp_ns (CLOCK_REALTIME when the bridge wrote it)
                  -> the viewer's receipt (same host, same clock), p50/p99 over every robot
                  status every viewer received: DDS delivery + the console's display thinning
                  (the latest status at most every 33 ms) + the console + the WebSocket.
Exit 0 when every figure was measured, 1 when one could not be (never on a figure's value).

usage: console_bench.py BIN SRC [--seconds 20] [--viewers 1,10] [--json FILE]"""
import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "tests", "console"))
import console_session as cs  # noqa: E402


def api_stats(console, token):
    status, _, body = cs.http_request(console.host, console.port, "GET", "/api/stats",
                                      headers={"Cookie": "rehab_console=" + token})
    if status != 200:
        return None
    return json.loads(body)


def window(console, bed, token, seconds, n_viewers):
    """One measured window with `n_viewers` viewers (0: none)."""
    viewers = None
    if n_viewers:
        viewers = subprocess.Popen(["node", os.path.join(HERE, "viewers.mjs"), "ws://%s:%d/ws" % (console.host, console.port),
                                    token, bed.bed, str(n_viewers)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, text=True, bufsize=1)
        line = viewers.stdout.readline().strip()
        if line != "ready":
            rest = viewers.communicate(timeout=30)[0]
            raise cs.Failure("the %d viewers did not start: %s %s" % (n_viewers, line, rest))
    pids = bed.service_pids()
    s0 = api_stats(console, token)
    t0 = time.monotonic()
    c0, b0 = cs.cpu_of([console.pid]), cs.cpu_of(pids.values())
    v0 = cs.cpu_of([viewers.pid]) if viewers else {}
    l0 = cs.cpu_of([bed.proc.pid])
    time.sleep(seconds)
    c1, b1 = cs.cpu_of([console.pid]), cs.cpu_of(pids.values())
    v1 = cs.cpu_of([viewers.pid]) if viewers else {}
    l1 = cs.cpu_of([bed.proc.pid])
    dt = time.monotonic() - t0
    s1 = api_stats(console, token)
    r = {"viewers": n_viewers, "seconds": dt, "console_cores": cs.cores_used(c0, c1, dt),
         "bed_cores": cs.cores_used(b0, b1, dt), "bed_services": len([p for p in b1 if p in b0]),
         "launcher_cores": cs.cores_used(l0, l1, dt), "viewer_process_cores": cs.cores_used(v0, v1, dt) if viewers else 0.0,
         "load_avg_1min": os.getloadavg()[0]}
    if len(c1) != 1:
        raise cs.Failure("the console exited during the window")
    if s0 and s1:
        r["frames_per_s"] = (s1["frames_sent"] - s0["frames_sent"]) / dt
        r["dds_samples_per_s"] = (s1["samples"] - s0["samples"]) / dt
        r["console_latency_p50_us"] = s1["latency_p50_us"]
        r["console_latency_p99_us"] = s1["latency_p99_us"]
        r["dropped_in_window"] = s1["dropped"] - s0["dropped"]
    if viewers:
        viewers.stdin.write("stop\n")
        viewers.stdin.flush()
        out = viewers.communicate(timeout=30)[0]
        res = json.loads([l for l in out.splitlines() if l.startswith("{")][-1])
        lat = [x for v in res["viewers"] for x in v["latenciesMs"]]
        r["messages_per_viewer_per_s"] = sum(v["messages"] for v in res["viewers"]) / n_viewers / res["seconds"]
        r["kb_per_viewer_per_s"] = sum(v["bytes"] for v in res["viewers"]) / n_viewers / res["seconds"] / 1024
        r["dropped_notices"] = sum(v["droppedNotices"] for v in res["viewers"])
        r["viewers_closed"] = sum(1 for v in res["viewers"] if v["closed"] is not None)
        r["e2e_samples"] = len(lat)
        r["e2e_p50_ms"] = cs.percentile(lat, 50)
        r["e2e_p99_ms"] = cs.percentile(lat, 99)
    return r


def main():
    sys.stdout.reconfigure(line_buffering=True)
    p = argparse.ArgumentParser(description="The console's CPU beside the bed's, and its frames' latency.")
    p.add_argument("bin")
    p.add_argument("src")
    p.add_argument("--seconds", type=float, default=20.0, help="each window (default 20)")
    p.add_argument("--viewers", default="1,10", help="viewer counts, one window each (default 1,10)")
    p.add_argument("--json", metavar="FILE")
    a = p.parse_args()
    counts = [int(x) for x in a.viewers.split(",") if x]
    if not 5 <= a.seconds <= 600 or not counts or any(not 1 <= n <= 100 for n in counts):
        p.error("--seconds in [5, 600], --viewers counts in [1, 100]")
    cs.require_console()
    bed = cs.Bed("bench", repetitions=400)
    users = os.path.join(bed.folder, "users.json")
    cs.add_user(users, "viewer", "observer", "viewer-pass-1", [bed.bed])
    console = None
    results = []
    failures = []
    try:
        bed.start()
        console = cs.Console(bed, role="observer", users=users)
        console.wait_ready()
        print(console.ready_line)
        token = cs.login(console.host, console.port, "viewer", "viewer-pass-1")
        time.sleep(5)  # the console's discovery of every writer settles
        for n in [0] + counts:
            r = window(console, bed, token, a.seconds, n)
            results.append(r)
            print("window: %2d viewers, %.0f s: console %.3f cores, bed %.3f cores (%d services), ratio %.3f%s" %
                  (n, r["seconds"], r["console_cores"], r["bed_cores"], r["bed_services"],
                   r["console_cores"] / r["bed_cores"] if r["bed_cores"] else float("nan"),
                   "" if not n else "; %.0f msgs/s and %.0f kB/s per viewer" %
                   (r["messages_per_viewer_per_s"], r["kb_per_viewer_per_s"])))
    except cs.Failure as e:
        failures.append(str(e))
    finally:
        if console:
            console.stop()
        bed.stop()
    if failures:
        cs.fail("; ".join(failures))
    print()
    print("console beside its bed (same run, same windows); cores of one CPU; load average at the end of each window")
    print("%8s %9s %9s %9s %8s %10s %10s %10s %10s %8s %9s" % ("viewers", "console", "bed", "ratio", "frames/s",
                                                               "cons p50", "cons p99", "e2e p50", "e2e p99", "dropped",
                                                               "load avg"))
    for r in results:
        ratio = r["console_cores"] / r["bed_cores"] if r["bed_cores"] else float("nan")
        print("%8d %9.3f %9.3f %9.3f %8.0f %8.0fus %8.0fus %8.1fms %8.1fms %8s %9.2f" % (
            r["viewers"], r["console_cores"], r["bed_cores"], ratio, r.get("frames_per_s", float("nan")),
            r.get("console_latency_p50_us", float("nan")) if r["viewers"] else float("nan"),
            r.get("console_latency_p99_us", float("nan")) if r["viewers"] else float("nan"),
            r.get("e2e_p50_ms", float("nan")), r.get("e2e_p99_ms", float("nan")),
            r.get("dropped_in_window", "-"), r["load_avg_1min"]))
    print("(the launcher: %s cores; the viewers' own node process: %s cores — neither counted above)" %
          (", ".join("%.3f" % r["launcher_cores"] for r in results),
           ", ".join("%.3f" % r["viewer_process_cores"] for r in results if r["viewers"])))
    top = [r for r in results if r["viewers"] == max(counts)][0]
    ratio = top["console_cores"] / top["bed_cores"] if top["bed_cores"] else float("nan")
    print("ratio console(%d viewers) / bed: %.3f (target < 0.25: %s)" %
          (top["viewers"], ratio, "met" if ratio < 0.25 else "NOT met"))
    if a.json:
        json.dump({"bed": bed.bed, "windows": results, "ratio_top": ratio}, open(a.json, "w"), indent=1)
    missing = [r["viewers"] for r in results if r["viewers"] and (not r.get("e2e_samples") or "console_latency_p50_us" not in r)]
    if missing or not all(r["bed_cores"] > 0 for r in results):
        cs.fail("figures missing for the windows with %s viewers (no robot status received or no /api/stats)" % missing)
    return 0


if __name__ == "__main__":
    sys.exit(main())
