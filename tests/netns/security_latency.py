#!/usr/bin/env python3
"""Latency of the stimulation command hop with DDS Security off and on, measured in the same run.

Two network namespaces, `pc` and `board`, joined by a veth pair through a bridge (tests/netns/netns.py).
On the board, `netns_probe pong` answers every stimulation command (rehab/stim/command) at once with a
stimulator status (rehab/stim/status) carrying the command's sequence number; on the pc,
`netns_probe ping` writes commands at --rate Hz and takes the round trip on its steady clock. The
topics, QoS contracts and type support are the real ones. Plain: UDPv4 profile
(deploy/dds/hosts.xml), no security. Secure: the identities aan_coordinator (ping) and
stimulator_bridge (pong) of the bed from `rehab security` — authenticated, access-controlled, both
topics AES-GCM encrypted. Plain and secure rounds alternate (--rounds each) so the machine's load
affects both alike. Prints a table and the ratio secure/plain of the medians, round pair by round
pair (target: ≤ 2); with
--json FILE writes every figure. A benchmark: it fails only when a hop cannot be measured.

usage: security_latency.py BIN SRC [--count N] [--rate HZ] [--rounds R] [--json FILE]
"""
import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys

from netns import Network, host_profiles, last_json, new_folder, require_root, start


def main():
    sys.stdout.reconfigure(line_buffering=True)
    require_root("security_latency.py")
    p = argparse.ArgumentParser(description="Command-hop latency with DDS Security off and on (needs root).")
    p.add_argument("bin")
    p.add_argument("src")
    p.add_argument("--count", type=int, default=2000, help="round trips measured per round (default 2000)")
    p.add_argument("--rate", type=float, default=200, help="commands per second (default 200)")
    p.add_argument("--rounds", type=int, default=2, help="rounds of each kind, alternating (default 2)")
    p.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    a = p.parse_args()
    if a.count < 10 or a.rounds < 1 or not 1 <= a.rate <= 5000:
        p.error("--count ≥ 10, --rounds ≥ 1, --rate in [1, 5000]")
    probe = os.path.join(os.path.abspath(a.bin), "netns_probe")
    if not os.access(probe, os.X_OK):
        p.error("%s has no netns_probe (build the project)" % a.bin)
    folder = new_folder("latency")
    sec = os.path.join(folder, "security")
    bed = "lat%d" % os.getpid()
    rehab = os.path.join(os.path.abspath(a.bin), "rehab")
    for argv in (["init", "--dir", sec], ["issue", "aan_coordinator.%s,stimulator_bridge.%s" % (bed, bed), "--dir", sec]):
        mk = subprocess.run([rehab, "security"] + argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        if mk.returncode != 0:
            print("FAIL: rehab security %s: %s" % (argv[0], mk.stdout))
            return 1
    kinds = {"plain": (["--plain-benchmark"], ["--plain-benchmark"]),
             "secure": (["--security", sec, "--identity", "aan_coordinator." + bed],
                        ["--security", sec, "--identity", "stimulator_bridge." + bed])}
    net = Network(["pc", "board"])
    rounds = []
    try:
        duration = a.count / a.rate + 40  # the pong outlives the ping (matching included)
        for r in range(a.rounds):
            for kind, (ping_args, pong_args) in kinds.items():
                domain = 150 + (os.getpid() + 2 * r + (kind == "secure")) % 50
                common = ["--domain", str(domain), "--bed", bed, "--dds-profile", "rehab_participant_hosts"]
                pong = start(net, "board", [probe, "pong", "--duration", str(duration), "--dds-profiles",
                                            host_profiles(net, "board", folder)] + pong_args + common, folder,
                             "pong-%s-%d" % (kind, r))
                ping = start(net, "pc", [probe, "ping", "--count", str(a.count), "--rate", str(a.rate),
                                         "--dds-profiles", host_profiles(net, "pc", folder)] + ping_args + common,
                             folder, "ping-%s-%d" % (kind, r))
                ping.proc.wait(timeout=duration + 60)
                ping.finish()
                pong.finish()
                res = last_json(ping)
                res.update({"kind": kind, "round": r})
                rounds.append(res)
                print("%-6s round %d: p50 %7.1f µs  p90 %7.1f µs  p99 %7.1f µs  max %8.1f µs  (%d samples, %d lost)" %
                      (kind, r, res["p50_us"], res["p90_us"], res["p99_us"], res["max_us"], res["samples"],
                       res["lost"]))
                if not res["matched"] or res["samples"] == 0:
                    print("FAIL: the %s hop could not be measured (ping and pong never matched)" % kind)
                    return 1
    finally:
        net.remove()
    summary = {}
    for kind in kinds:
        rs = [r for r in rounds if r["kind"] == kind]
        summary[kind] = {k: statistics.median(r[k] for r in rs) for k in ("p50_us", "p90_us", "p99_us", "mean_us")}
    # Each secure round against the plain round just before it (the same moment of the machine's
    # load); the median of those ratios.
    pairs = [(p_, s_) for p_, s_ in zip([r for r in rounds if r["kind"] == "plain"],
                                        [r for r in rounds if r["kind"] == "secure"])]
    ratio = statistics.median(s_["p50_us"] / p_["p50_us"] for p_, s_ in pairs)
    ratio99 = statistics.median(s_["p99_us"] / p_["p99_us"] for p_, s_ in pairs)
    print()
    print("stimulation command → stimulator status round trip, pc ↔ board (veth + bridge), %d × %d at %.0f Hz" %
          (a.rounds, a.count, a.rate))
    for kind in kinds:
        s = summary[kind]
        print("  %-6s p50 %7.1f µs   p90 %7.1f µs   p99 %7.1f µs   mean %7.1f µs" %
              (kind, s["p50_us"], s["p90_us"], s["p99_us"], s["mean_us"]))
    print("  secure / plain, median over the %d round pairs: p50 %.2f×, p99 %.2f× (target ≤ 2× : %s)" %
          (len(pairs), ratio, ratio99, "met" if ratio <= 2 else "NOT met"))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rounds": rounds, "summary": summary, "ratio_p50": ratio, "ratio_p99": ratio99,
                       "count": a.count, "rate_hz": a.rate, "load_avg_1min": os.getloadavg()[0]}, f, indent=1)
    shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
