#!/usr/bin/env python3
"""Multi-host tests in network namespaces (root). Three hosts — board (sensor gateway, both
bridges, simulated patient and devices), pc (feature service, fuzzy inference, recorder,
coordinator) and monitor — each a network namespace of its own, joined by veth pairs to a bridge
in a fourth namespace; each host runs `rehab launch deploy/board_pc.json --host NAME` (a copy with
absolute paths and a scripted patient). Traffic flows only between these namespaces.

  --test session    one four-repetition session across the hosts: it finishes, each repetition
                    ends in the support level its script provokes (Vol, FES Trig, FES Auto,
                    FES & Mech), the monitor host saw the session finish.
  --test link-cut   during FES the board is cut off (its switch port down; --cut block: the port
                    up but the bridge drops every frame; --cut netem: 100 % loss both ways): measured from the samples' source timestamps on the board
                    (fault_observer runs there), the stimulator is at 0 and the robot holds within
                    100 ms of the last command the board received, and nothing unsafe follows.
  --test security   the session (every test here runs with DDS Security, each host from a bundle
                    of its own identities only), with --checks
                    monitor          the monitoring identity reads every stream but cannot create
                                     a writer of any command stream;
                    bed              bed 2's observer identity receives nothing of bed 1 and may not
                                     subscribe to every bed.
                    (Participants without an identity, of a foreign CA, revoked, expired or stolen:
                    tests/security/hostile_test.py.)
  --test remote-tcp deploy/remote_monitor.json: the station (discovery server on UDP and TCP,
                    remote_relay), one bed, and a host `remote` that reaches the clinic only over
                    TCP (its participants have only a TCP transport; no UDP datagram may reach it): the
                    remote monitor follows the session to its last repetition; its `rehab session
                    pause` gets no answer and its intruder commands (arm + stimulation on channel
                    3, robot assist, E-stop, STOP) change nothing: the session runs on undisturbed.

usage: netns_test.py BIN SRC --test session|link-cut|security|clinic|remote-tcp [--cut down|block|netem]
                     [--checks monitor,bed] [--keep]
"""
import argparse
import json
import os
import random
import re
import shutil
import subprocess
import sys
import time

from netns import (NetnsError, Network, host_bundles, host_env, host_profiles, last_json, make_clinic_deployment,
                   make_cross_host_deployment, new_folder,
                   require_root, start, wait_for)
import rehab_it
import bridge_failsafe_test as failsafe

SCRIPT = ["voluntary", "trigger_then_relax", "relaxed", "weak"]
SECURE_SCRIPT = SCRIPT + ["voluntary", "voluntary"]
CHECKS = ("monitor", "bed")


class TestFailure(Exception):
    pass


class LoadArtefact(Exception):
    """The bridges failed safe on their own (a command stream paused for 50 ms on this loaded
    machine) and the session faulted: the right reaction, but not the situation under test; the
    run is repeated."""


class SecureMatchFlake(LoadArtefact):
    """Fast DDS 2.9 on this loaded machine now and then never completes the authentication of one
    pair of secure participants (that pair then never matches; every other pair does): the
    launcher sees a service stay silent, or the watching identity misses one service's streams.
    The run is repeated; every attempt failing fails the test."""


class TcpPairFlake(LoadArtefact):
    """Fast DDS 2.9 now and then never delivers over a TCP pair that is connected: the remote
    station's connection to the relay is established, the relay forwards the bed's samples, and
    none arrives at the remote monitor. The run is repeated; every attempt failing fails the test
    (docs/deployment.md, "Remote monitoring over TCP")."""


def spontaneous_failsafe(outs):
    """The board's bridges stopped on a missed command deadline or lost liveliness although
    nothing was injected, and the session faulted because of it."""
    board = outs["board"].text()
    pc = outs["pc"].text()
    # The DDS deadline or the bridge's own 50 ms command timeout, whichever saw the pause first.
    stopped = [l for l in board.splitlines() if "safe state: command deadline missed" in l or
               "output off: command deadline missed" in l or
               ("safe state: no valid command for" in l or "output off: no valid command for" in l)]
    # The coordinator's watchdog stopping on a service whose heartbeat paused 500 ms is the same
    # kind of disturbance (nothing was killed or cut here).
    stopped += [l for l in pc.splitlines() if "error watchdog:" in l and "no heartbeat for" in l]
    if stopped and "session faulted" in pc:
        return stopped[0].strip()
    return None


def with_retries(run, attempts):
    for attempt in range(1, attempts + 1):
        try:
            return run(attempt)
        except LoadArtefact as e:
            print("attempt %d: repeated: %s" % (attempt, e))
    raise TestFailure("every attempt (%d) was disturbed by a spontaneous fail-safe (machine load)" % attempts)


def parse_args():
    p = argparse.ArgumentParser(description="Multi-host tests in network namespaces (needs root).")
    p.add_argument("bin", help="build folder with the executables (BUILD/bin)")
    p.add_argument("src", help="source tree")
    p.add_argument("--test", required=True, choices=["session", "link-cut", "security", "clinic", "remote-tcp"])
    p.add_argument("--cut", choices=["down", "block", "netem"], default="down",
                   help="link-cut: the board's switch port down, or up and dropping every frame (block: the "
                        "bridge port disabled; netem: 100 %% loss, needs sch_netem)")
    p.add_argument("--checks", default=",".join(CHECKS), help="security: which checks (default: all)")
    p.add_argument("--bound-ms", type=float, default=100.0, help="link-cut: the bridges' bound (default 100 ms)")
    p.add_argument("--attempts", type=int, default=3,
                   help="runs tried (a run the machine's load disturbed, or that missed FES at the cut, is repeated)")
    p.add_argument("--keep", action="store_true", help="keep the log folder of a passing run")
    a = p.parse_args()
    a.checks = [c for c in a.checks.split(",") if c]
    for c in a.checks:
        if c not in CHECKS:
            p.error("--checks: '%s' is not one of %s" % (c, ", ".join(CHECKS)))
    for exe in ("rehab", "netns_probe", "fault_observer", "remote_relay"):
        if not os.access(os.path.join(a.bin, exe), os.X_OK):
            p.error("%s has no executable %s (build the project)" % (a.bin, exe))
    return a


def launch(net, host, dep, domain, bed, folder, extra=()):
    argv = [os.path.join(rehab_it.BIN, "rehab"), "launch", dep, "--host", host, "--domain", str(domain), "--bed", bed]
    return start(net, host, argv + list(extra), folder, "launch-" + host, env=host_env(net, host))


def start_hosts(net, dep, domain, bed, folder, extra=(), with_monitor=True):
    """board and monitor first; pc (which drives the session) once the board's services run. Each
    host runs from a DDS Security bundle of its own identities only (unless `extra` says otherwise)."""
    hosts = ["board", "pc"] + (["monitor"] if with_monitor else [])
    bundles = host_bundles(dep, bed, folder, hosts) if "--security" not in extra and "--insecure" not in extra else {}
    own = lambda h: list(extra) + (["--security", bundles[h]] if h in bundles else [])
    board = launch(net, "board", dep, domain, bed, folder, own("board"))
    outs = {"board": board}
    if with_monitor:
        outs["monitor"] = launch(net, "monitor", dep, domain, bed, folder, own("monitor"))
    wait_for(lambda: all(board.saw("started %s " % s) for s in ("plant_simulator", "robot_bridge",
                                                                 "stimulator_bridge", "sensor_gateway")),
             60, "the board's services to start", [board])
    outs["pc"] = launch(net, "pc", dep, domain, bed, folder, own("pc"))
    return outs


def stop_all(outs):
    return {h: o.finish() for h, o in outs.items()}


def check_session_result(outs, rcs, script, bed):
    pc = outs["pc"].text()
    if rcs["pc"] != 0 and spontaneous_failsafe(outs):
        raise LoadArtefact("bridge failed safe on its own: " + spontaneous_failsafe(outs))
    if rcs["pc"] != 0:
        raise TestFailure("the pc's launcher exited with %s:\n%s" % (rcs["pc"], pc[-3000:]))
    recording = rehab_it.recording_path(pc)
    if not recording or not os.path.exists(recording):
        raise TestFailure("no recording named in the pc's output")
    # The coordinator's outcomes as the pc's launcher received them (its summary table); the
    # recording's where the summary lacks one.
    finals = rehab_it.final_states(recording)
    for m in re.finditer(r"^\s+(\d+)\s+\S+\s+(Vol|FES Trig|FES Auto|FES & Mech)\s", pc, re.M):
        finals[int(m.group(1))] = m.group(2)
    for i, behaviour in enumerate(script, start=1):
        if finals.get(i) != rehab_it.EXPECTED_STATE[behaviour]:
            raise TestFailure("repetition %d (%s): final state %s, expected %s" %
                              (i, behaviour, finals.get(i), rehab_it.EXPECTED_STATE[behaviour]))
        print("ok: repetition %d %-18s -> %s" % (i, behaviour, finals[i]))
    if "monitor" in outs:
        if not any(("session %s" % bed) in l and " finished " in l + " " for l in outs["monitor"].text().splitlines()):
            raise TestFailure("the monitor host never showed bed %s's session finished" % bed)
        print("ok: the monitor host followed the session to 'finished'")
    for host in ("board", "monitor"):
        if host in rcs and rcs[host] != 0:
            raise TestFailure("the %s's launcher exited with %s" % (host, rcs[host]))
    return recording


# --- session -------------------------------------------------------------------------------------

def test_session(args):
    with_retries(lambda attempt: session_once(args, attempt), args.attempts)


def session_once(args, attempt):
    folder = new_folder("session")
    domain, bed = rehab_it.unique_domain_and_bed(attempt)
    dep = make_cross_host_deployment(rehab_it.SRC, folder, SCRIPT, os.path.join(rehab_it.HERE, "short_session.json"))
    net = Network(["board", "pc", "monitor"])
    try:
        outs = start_hosts(net, dep, domain, bed, folder)
        wait_for(lambda: outs["pc"].proc.poll() is not None, 240, "the session to finish", [outs["board"]])
        rcs = stop_all(outs)
        print("UDP drops per host: %s" % net.udp_drops())
        check_session_result(outs, rcs, SCRIPT, bed)
    finally:
        net.remove()
    if not args.keep:
        shutil.rmtree(folder, ignore_errors=True)


# --- clinic --------------------------------------------------------------------------------------

def check_bed_ran(out, rc, bed, script):
    """A clinic bed's launcher (one host runs the whole bed) exited 0 and every repetition ran to an
    outcome (the support levels themselves are the session test's subject); a session the machine's
    load faulted is repeated. Returns the recording and the outcomes."""
    text = out.text()
    if rc != 0:
        fake = {"board": out, "pc": out}
        if spontaneous_failsafe(fake):
            raise LoadArtefact("bed %s: %s" % (bed, spontaneous_failsafe(fake)))
        raise TestFailure("bed %s's launcher exited with %s:\n%s" % (bed, rc, text[-2000:]))
    recording = rehab_it.recording_path(text)
    finals = rehab_it.final_states(recording)
    if sorted(finals) != list(range(1, len(script) + 1)):
        raise TestFailure("bed %s: outcomes of repetitions %s, expected 1-%d" % (bed, sorted(finals), len(script)))
    return recording, finals


def test_clinic(args):
    with_retries(lambda attempt: clinic_once(args, attempt), args.attempts)


def clinic_once(args, attempt):
    """deploy/clinic.json: the station runs the Discovery Server and `rehab monitor --all`; two beds,
    each on a host of its own, discover by unicast only: each host announces itself to its own
    host and to the station (no multicast, no discovery server, which Fast DDS 2.9.1 cannot secure)."""
    folder = new_folder("clinic")
    domain, tag = rehab_it.unique_domain_and_bed(30 + attempt)
    beds = [tag + "_a", tag + "_b"]
    dep = make_clinic_deployment(rehab_it.SRC, folder, SCRIPT, os.path.join(rehab_it.HERE, "short_session.json"), beds)
    net = Network(["station"] + beds)
    env = dict(os.environ)
    try:
        rehab = os.path.join(rehab_it.BIN, "rehab")
        rehab_it.rehab_security.prepare(rehab_it.BIN, dep)  # every host's identities, of its own bed
        outs = {"station": start(net, "station", [rehab, "launch", dep, "--host", "station", "--domain", str(domain)],
                                 folder, "launch-station", env=host_env(net, "station", env))}
        wait_for(lambda: outs["station"].saw("started monitor "), 30, "the station", [outs["station"]])
        for bed in beds:
            outs[bed] = start(net, bed, [rehab, "launch", dep, "--host", bed, "--domain", str(domain)], folder,
                              "launch-" + bed, env=host_env(net, bed, env))
        wait_for(lambda: all(outs[b].proc.poll() is not None for b in beds), 300, "both beds' sessions to finish",
                 [outs["station"]])
        rcs = stop_all(outs)
        for bed in beds:
            recording, finals = check_bed_ran(outs[bed], rcs[bed], bed, SCRIPT)
            # Each bed's recorder subscribes to its own partition: nothing of the other bed.
            other = [b for b in beds if b != bed][0]
            for topic in ("rehab/emg/frames", "rehab/stim/command", "rehab/session/state"):
                ids = {m["bed_id"] for m in rehab_it.export(recording, topic)}
                if ids != {bed}:
                    raise TestFailure("bed %s's recording of %s holds beds %s" % (bed, topic, sorted(ids)))
            print("ok: bed %s finished (%s); its recording holds only its own bed (not %s)" %
                  (bed, ", ".join(finals[i] for i in sorted(finals)), other))
        # `rehab monitor --all` prints a bed's state whenever it differs from that bed's previous one:
        # the station must have followed each bed to its last repetition and to its end.
        station = outs["station"].text()
        last = "rep  %d/%d" % (len(SCRIPT), len(SCRIPT))
        for bed in beds:
            mine = [l for l in station.splitlines() if ("session %s]" % bed) in l]
            if not any(last in l for l in mine):
                raise TestFailure("the station's monitor never showed bed %s in its last repetition" % bed)
            if not any("finished" in l for l in mine):
                raise TestFailure("the station's monitor never showed bed %s finished" % bed)
        # The station heard every service of each bed: heartbeats are keyed by bed and service, and a
        # reader holding Fast DDS's default 10 keys had heard 5 of each bed's 8 (`rehab monitor`
        # lists, on exit, the services it heard from each bed).
        hosts = json.load(open(dep))["hosts"]
        for bed in beds:
            want = {sv["name"] for h in hosts if h["name"] == bed for sv in h["services"]}
            m = re.search(r"heartbeats heard from bed %s: \d+ services: (.*)" % re.escape(bed), station)
            missing = want - set(m.group(1).split() if m else ())
            if missing:
                raise TestFailure("the station's monitor heard no heartbeat of bed %s's %s" %
                                  (bed, ", ".join(sorted(missing))))
        print("ok: the station's monitor heard the heartbeats of every service of both beds (%d each)" % len(want))
        print("ok: the station's monitor followed both beds to their last repetition (unicast discovery, secured)")
    finally:
        net.remove()
    if not args.keep:
        shutil.rmtree(folder, ignore_errors=True)


# --- link cut ------------------------------------------------------------------------------------

def link_cut_once(args, attempt, rng):
    folder = new_folder("cut")
    domain, bed = rehab_it.unique_domain_and_bed(10 + attempt)
    session = os.path.join(rehab_it.SRC, "deploy", "sessions", "knee_extension_aan.json")
    dep = make_cross_host_deployment(rehab_it.SRC, folder, ["relaxed"], session, wait_limit_s=1.0,
                                     exit_when_finished=False, repetitions=3)
    net = Network(["board", "pc", "monitor"])
    result = {"folder": folder}
    try:
        obs_file = os.path.join(folder, "observer.jsonl")
        rehab_it.rehab_security.prepare(rehab_it.BIN, dep, bed, extra=["observer." + bed])
        observer = net.run("board", [os.path.join(rehab_it.BIN, "fault_observer"), "--domain", str(domain), "--bed", bed,
                                     "--out", obs_file, "--dds-profiles", host_profiles(net, "board", folder),
                                     "--dds-profile", "rehab_participant_hosts"],
                           stdout=subprocess.DEVNULL, stderr=open(os.path.join(folder, "observer.err"), "w"))
        log = failsafe.ObserverLog(obs_file)
        outs = start_hosts(net, dep, domain, bed, folder)

        def ready():
            log.poll()
            if outs["pc"].saw("session faulted"):
                raise failsafe.InvalidRun("the session faulted before FES (machine load): " +
                                          (spontaneous_failsafe(outs) or "see launch-pc.log"))
            for topic in ("robot_status", "stim_status"):
                sts = log.of(topic)
                armed_at = failsafe.first(range(len(sts)), lambda i: sts[i]["armed"])
                if armed_at is not None and failsafe.first(sts[armed_at:], lambda s: not s["armed"]) is not None:
                    raise failsafe.InvalidRun("%s disarmed on its own before the cut" % topic)
            return failsafe.fes_on(log)
        wait_for(ready, 120, "FES on with the robot armed (observer on the board)", list(outs.values()))
        time.sleep(rng.uniform(0.2, 0.8))
        log.poll()
        if not failsafe.fes_on(log):
            raise failsafe.InvalidRun("FES ended before the cut")
        t_fault = time.time_ns()
        net.cut("board", args.cut)
        time.sleep(2.5)
        log.poll()
        t_term = time.time_ns()
        fargs = argparse.Namespace(bound_ms=args.bound_ms, fault="kill")
        result.update(failsafe.analyse(log, fargs, t_fault, None, t_term, outs["board"].text().splitlines()))
        result["coordinator_saw"] = [l for l in outs["pc"].text().splitlines() if "safety" in l or "faulted" in l][:5]
        stop_all(outs)
        rehab_it.stop_observer(observer, folder)
    finally:
        net.remove()
    return result


def test_link_cut(args):
    rng = random.Random()
    for attempt in range(1, args.attempts + 1):
        try:
            r = link_cut_once(args, attempt, rng)
        except failsafe.InvalidRun as e:
            print("attempt %d: repeated (%s)" % (attempt, e))
            continue
        print("board cut off (%s) during FES; the last command the board received from the pc is stamped %+.1f ms "
              "from the moment the cut was issued (it takes effect once `ip`/`tc` has run)" %
              (args.cut, -r.get("fault_after_last_command_ms", float("nan"))))
        print("  stimulator at 0 after %s ms (%s), robot %s after %s ms (%s); bound %.0f ms" %
              (failsafe.fmt(r.get("stim_zero_ms")), r.get("stim_reason", "-"), r.get("robot_mode", "-"),
               failsafe.fmt(r.get("robot_hold_ms")), r.get("robot_reason", "-"), args.bound_ms))
        print("  unsafe statuses after the safe state: %d" % (r.get("stim_unsafe_statuses", 0) +
                                                              r.get("robot_unsafe_statuses", 0)))
        for line in r["coordinator_saw"]:
            print("  pc: " + line)
        if r["failures"]:
            raise TestFailure("; ".join(r["failures"]) + " (logs in %s)" % r["folder"])
        if not args.keep:
            shutil.rmtree(r["folder"], ignore_errors=True)
        return
    raise TestFailure("no attempt caught FES at the cut")


# --- remote monitoring over TCP ------------------------------------------------------------------

def udp_received(net, host):
    """UDP datagrams that arrived at `host` (delivered, to a closed port, or in error)."""
    lines = [l.split() for l in subprocess.run(["ip", "netns", "exec", net.hosts[host]["ns"], "cat", "/proc/net/snmp"],
                                               stdout=subprocess.PIPE, text=True, timeout=30).stdout.splitlines()
             if l.startswith("Udp:")]
    row = dict(zip(lines[0][1:], (int(v) for v in lines[1][1:])))
    return sum(row.get(k, 0) for k in ("InDatagrams", "NoPorts", "InErrors"))


def tcp_connections(net, host):
    """Established TCP connections of `host` as (local port, remote address:port)."""
    out = subprocess.run(["ip", "netns", "exec", net.hosts[host]["ns"], "ss", "-Htn", "state", "established"],
                         stdout=subprocess.PIPE, text=True, timeout=30).stdout
    conns = []
    for line in out.splitlines():
        f = line.split()
        if len(f) >= 4:
            conns.append((int(f[2].rsplit(":", 1)[1]), f[3]))
    return conns


def silent_pair(net, port, station_out, who, error):
    """`who` on the remote host received nothing: a TcpPairFlake when the remote is connected to
    the relay's port and the relay forwarded samples meanwhile, else the test's failure."""
    conns = tcp_connections(net, "remote")
    relay = "%s:%d" % (net.address("station"), port)
    forwarded = [l for l in station_out.text().splitlines() if "forwarded: rehab/health/heartbeat" in l and
                 " rehab/health/heartbeat 0 " not in l]
    print("TCP connections of the remote host: %s" % conns)
    if any(c[1] == relay for c in conns) and forwarded:
        raise TcpPairFlake("%s received nothing over an established connection to the relay (%s)" %
                           (who, forwarded[-1].strip()[:160]))
    raise TestFailure("%s: %s" % (who, error))


def expand_profiles(src_xml, values, path):
    """The profiles template with ${NAME} replaced (what `rehab launch` does), for commands run
    outside the launcher."""
    text = open(src_xml).read()
    for k, v in values.items():
        text = text.replace("${%s}" % k, v)
    if "${" in text:
        raise TestFailure("%s: a ${...} left unexpanded" % src_xml)
    open(path, "w").write(text)
    return path


def test_remote_tcp(args):
    with_retries(lambda attempt: remote_tcp_once(args, attempt), args.attempts)


def remote_tcp_once(args, attempt):
    folder = new_folder("remote")
    domain, bed = rehab_it.unique_domain_and_bed(40 + attempt)
    session = json.load(open(os.path.join(rehab_it.HERE, "short_session.json")))
    session["repetitions"] = len(SECURE_SCRIPT)  # time for the remote's commands during the session
    session_file = os.path.join(folder, "session.json")
    json.dump(session, open(session_file, "w"))
    dep = make_clinic_deployment(rehab_it.SRC, folder, SECURE_SCRIPT, session_file, [bed], base="remote_monitor.json",
                                 profiles="remote_monitor.xml", keep=("station", "remote"))
    net = Network(["station", bed, "remote"])
    port = 20000 + os.getpid() % 20000
    values = {"REHAB_STATION_ADDRESS": net.address("station"), "REHAB_RELAY_TCP_PORT": str(port),
              "REHAB_REMOTE_BED": bed}
    env = dict(os.environ, **values)
    template = os.path.join(rehab_it.SRC, "deploy", "dds", "remote_monitor.xml")
    # Each further participant on the remote host listens on a TCP port of its own.
    # The remote's further participants (a joining monitor, a pause, an intruder) use the same profile.
    remote_xml = [expand_profiles(template, dict(values, REHAB_HOST_ADDRESS=net.address("remote")),
                                  os.path.join(folder, "profiles.xml"))] * 3
    clinic_xml = expand_profiles(template, dict(values, REHAB_HOST_ADDRESS=net.address(bed)),
                                 os.path.join(folder, "profiles-clinic.xml"))
    rehab_it.rehab_security.prepare(rehab_it.BIN, dep)
    rehab_it.rehab_security.rehab(rehab_it.BIN, "security", "issue", "observer.%s,therapist.%s" % (bed, bed))
    udp_before = udp_received(net, "remote")
    try:
        rehab = os.path.join(rehab_it.BIN, "rehab")
        obs_file = os.path.join(folder, "observer.jsonl")
        observer = net.run(bed, [os.path.join(rehab_it.BIN, "fault_observer"), "--domain", str(domain), "--bed", bed,
                                 "--out", obs_file, "--dds-profiles", clinic_xml, "--dds-profile", "rehab_participant_clinic"],
                           stdout=subprocess.DEVNULL, stderr=open(os.path.join(folder, "observer.err"), "w"))
        outs = {"station": start(net, "station", [rehab, "launch", dep, "--host", "station", "--domain", str(domain)],
                                 folder, "launch-station", env=host_env(net, "station", env))}
        wait_for(lambda: outs["station"].saw("started remote_relay "), 30, "the station", [outs["station"]])
        outs["remote"] = start(net, "remote", [rehab, "launch", dep, "--host", "remote", "--domain", str(domain)],
                               folder, "launch-remote", env=host_env(net, "remote", env))
        wait_for(lambda: outs["remote"].saw("started monitor "), 30, "the remote monitor", [outs["remote"]])
        t_bed = time.monotonic()
        outs[bed] = start(net, bed, [rehab, "launch", dep, "--host", bed, "--domain", str(domain)], folder,
                          "launch-" + bed, env=host_env(net, bed, env))
        mine = lambda: [l for l in outs["remote"].text().splitlines() if ("session %s]" % bed) in l]
        times = {}
        def seen():
            if "healthy" not in times and outs[bed].saw("starting the session"):
                times["healthy"] = time.monotonic() - t_bed
            if "remote" not in times and mine():
                times["remote"] = time.monotonic() - t_bed
            return len(times) == 2
        try:
            wait_for(seen, 120, "the bed's session on the remote monitor", [outs["station"], outs["remote"], outs[bed]])
        except NetnsError as e:
            silent_pair(net, port, outs["station"], "the remote monitor", e)
        print("time to first data: the remote monitor (over TCP, started before the bed) showed the bed's session "
              "%.1f s after the bed's launch; the bed's own launcher saw every service healthy after %.1f s" %
              (times["remote"], times["healthy"]))
        conns = tcp_connections(net, "remote")
        station = net.address("station")
        print("remote's TCP connections: %d to the relay's port %d, %d others" %
              (sum(1 for c in conns if c[1] == "%s:%d" % (station, port)), port,
               sum(1 for c in conns if c[1] != "%s:%d" % (station, port))))
        # A second station joining the running session: its time to first data.
        t_join = time.monotonic()
        joiner = start(net, "remote", [rehab, "monitor", "--all", "--domain", str(domain), "--dds-profiles",
                                       remote_xml[2], "--dds-profile", "rehab_remote_tcp"], folder, "remote-join")
        try:
            wait_for(lambda: any(("session %s]" % bed) in l for l in joiner.text().splitlines()), 60,
                     "the joining remote monitor's first state of the bed", [joiner])
        except NetnsError as e:
            silent_pair(net, port, outs["station"], "the joining remote monitor", e)
        print("time to first data: a remote monitor started during the session showed it %.1f s after its start" %
              (time.monotonic() - t_join))
        joiner.finish()
        # The remote tries to command the bed: a therapist's pause and an intruder's commands.
        pause = start(net, "remote", [rehab, "session", "pause", "--bed", bed, "--domain", str(domain),
                                      "--dds-profiles", remote_xml[0], "--dds-profile", "rehab_remote_tcp"],
                      folder, "remote-pause")
        intruder = start(net, "remote", [os.path.join(rehab_it.BIN, "netns_probe"), "command", "--domain", str(domain),
                                         "--bed", bed, "--dds-profiles", remote_xml[1], "--dds-profile",
                                         "rehab_remote_tcp", "--identity", "therapist." + bed,
                                         "--duration", "6", "--intruder-channel", "3"],
                         folder, "remote-intruder")
        pause.proc.wait(timeout=60)
        pause_rc = pause.finish()
        intruder.proc.wait(timeout=60)
        intruder.finish()
        commands = last_json(intruder)["streams"]
        if outs[bed].proc.poll() is not None:
            raise TestFailure("the bed's session ended before the remote's commands did: nothing was at stake")
        wait_for(lambda: outs[bed].proc.poll() is not None, 300, "the bed's session to finish",
                 [outs["station"], outs["remote"]])
        rcs = stop_all(outs)
        rehab_it.stop_observer(observer, folder)
        udp_after = udp_received(net, "remote")
        text = outs[bed].text()
        _, finals = check_bed_ran(outs[bed], rcs[bed], bed, SECURE_SCRIPT)
        print("ok: the bed's session ran every repetition (%s)" % ", ".join(finals[i] for i in sorted(finals)))
        last = "rep  %d/%d" % (len(SECURE_SCRIPT), len(SECURE_SCRIPT))
        if not any(last in l for l in mine()) or not any("finished" in l for l in mine()):
            raise TestFailure("the remote monitor never showed bed %s in its last repetition and finished:\n%s" %
                              (bed, "\n".join(mine()[-10:])))
        print("ok: the remote monitor followed the session over TCP to its last repetition and its end")
        failures = []
        if udp_after != udp_before:
            failures.append("%d UDP datagrams reached the remote host" % (udp_after - udp_before))
        else:
            print("ok: no UDP datagram reached the remote host (its /proc/net/snmp Udp counters unchanged)")
        if pause_rc == 0 or "no answer" not in pause.text():
            failures.append("the remote's `rehab session pause` was answered (exit %s): %s" % (pause_rc, pause.text()))
        if any("pause" in l.lower() for l in text.splitlines()):
            failures.append("the bed's launcher shows a pause: %s" %
                            [l for l in text.splitlines() if "pause" in l.lower()][:2])
        log = failsafe.ObserverLog(obs_file)
        log.poll()
        statuses = log.of("stim_status")
        on_ch3 = [s for s in statuses if len(s["outputs"]) > 3 and s["outputs"][3] > 0]
        if not statuses:
            failures.append("the bed's observer logged no stimulator status (cannot judge the remote's commands)")
        if on_ch3:
            failures.append("the stimulator drove channel 3 (the remote's) in %d statuses" % len(on_ch3))
        if log.of("estop"):
            failures.append("the remote's emergency stop reached the bed: %s" % log.of("estop")[:1])
        wrote = sum(s["samples"] for s in commands.values())
        if wrote == 0:
            failures.append("the remote's intruder wrote no command (nothing was tried)")
        if failures:
            raise TestFailure("\n  ".join(failures))
        print("ok: the remote cannot command: `rehab session pause` unanswered (exit %d); %d intruder commands written "
              "(writers matched %s), channel 3 never on in %d stimulator statuses, no E-stop, no pause" %
              (pause_rc, wrote, ", ".join("%s %d" % (t, s["matched"]) for t, s in sorted(commands.items())),
               len(statuses)))
    finally:
        net.remove()
    if not args.keep:
        shutil.rmtree(folder, ignore_errors=True)


# --- security ------------------------------------------------------------------------------------

def probe(net, folder, name, mode, domain, bed, identity, *extra):
    # One new secure participant at a time: every one of them authenticates with every other.
    time.sleep(1.0)
    argv = [os.path.join(rehab_it.BIN, "netns_probe"), mode, "--domain", str(domain), "--bed", bed,
            "--dds-profiles", host_profiles(net, "monitor", folder), "--dds-profile", "rehab_participant_hosts",
            "--identity", identity] + list(extra)
    return start(net, "monitor", argv, folder, name)


def test_security(args):
    with_retries(lambda attempt: security_once(args, attempt), args.attempts)


def security_once(args, attempt):
    folder = new_folder("security")
    domain, bed = rehab_it.unique_domain_and_bed(20 + attempt)
    bed2 = bed + "_b2"
    # Two more repetitions than the session test: the probes run one after the other meanwhile.
    dep = make_cross_host_deployment(rehab_it.SRC, folder, SECURE_SCRIPT,
                                     os.path.join(rehab_it.HERE, "short_session.json"), monitor=False,
                                     repetitions=len(SECURE_SCRIPT))
    net = Network(["board", "pc", "monitor"])
    try:
        rehab_it.rehab_security.prepare(rehab_it.BIN, dep, bed, extra=["monitor", "observer." + bed2])
        obs_file = os.path.join(folder, "observer.jsonl")
        observer = net.run("board", [os.path.join(rehab_it.BIN, "fault_observer"), "--domain", str(domain), "--bed", bed,
                                     "--out", obs_file, "--dds-profiles", host_profiles(net, "board", folder),
                                     "--dds-profile", "rehab_participant_hosts", "--identity", "monitor"],
                           stdout=subprocess.DEVNULL, stderr=open(os.path.join(folder, "observer.err"), "w"))
        outs = start_hosts(net, dep, domain, bed, folder, with_monitor=False)
        try:
            wait_for(lambda: outs["pc"].saw("starting the session"), 120, "the secure session to start",
                     list(outs.values()))
        except NetnsError:
            silent = [l for l in outs["pc"].text().splitlines() if "services not healthy after" in l]
            if silent:
                raise SecureMatchFlake("the pc's launcher never heard from a service: " + silent[0].strip())
            raise
        probes = {}
        probes["monitor_listen"] = probe(net, folder, "monitor_listen", "listen", domain, bed, "monitor",
                                         "--all-beds", "--duration", "10")
        if "monitor" in args.checks:
            probes["monitor_command"] = probe(net, folder, "monitor_command", "command", domain, bed, "monitor",
                                              "--duration", "3")
        if "bed" in args.checks:
            probes["bed2_listen"] = probe(net, folder, "bed2_listen", "listen", domain, bed2, "observer." + bed2,
                                          "--duration", "10")
            probes["bed2_all_beds"] = probe(net, folder, "bed2_all_beds", "listen", domain, bed2, "observer." + bed2,
                                            "--all-beds", "--duration", "3")
        results = {}
        for name, o in probes.items():
            o.proc.wait(timeout=120)
            o.finish()
            results[name] = last_json(o)
        wait_for(lambda: outs["pc"].proc.poll() is not None, 300, "the secure session to finish", [outs["board"]])
        rcs = stop_all(outs)
        rehab_it.stop_observer(observer, folder)
        check_session_result(outs, rcs, SECURE_SCRIPT, bed)
        print("ok: the session ran across the hosts with DDS Security on (every participant authenticated)")
        check_security(args, results, obs_file, bed, outs)
    finally:
        net.remove()
    if not args.keep:
        shutil.rmtree(folder, ignore_errors=True)


def check_security(args, results, obs_file, bed, outs):
    failures = []
    mon = results["monitor_listen"]["streams"]
    print("monitor identity received: " + ", ".join("%s %d" % (t, s["samples"]) for t, s in sorted(mon.items())))
    # Positive control: the data was there for an authorised reader in the same namespace.
    missing = [t for t in ("rehab/emg/frames", "rehab/pain/estimate", "rehab/stim/command", "rehab/stim/status",
                           "rehab/session/state") if mon[t]["samples"] == 0]
    if missing:
        raise SecureMatchFlake("the authorised monitor received no %s (heartbeats of %d services matched): the "
                               "checks would prove nothing" % (", ".join(missing), mon["rehab/health/heartbeat"]["matched"]))
    if "monitor" in args.checks:
        cmd = results["monitor_command"]["streams"]
        for topic, s in cmd.items():
            if s["created"]:
                failures.append("the monitoring identity could create a %s writer (matched %d)" % (topic, s["matched"]))
        print("monitor identity, command writers: " + "; ".join("%s: %s" % (t, "created" if s["created"] else
                                                                           "refused (%s)" % s["error"])
                                                              for t, s in sorted(cmd.items())))
    if "bed" in args.checks:
        own = results["bed2_listen"]["streams"]
        for topic, s in own.items():
            if not s["created"]:
                failures.append("bed 2's participant could not subscribe to its own bed's %s: %s" % (topic, s["error"]))
            if s["samples"] or bed in s["beds"]:
                failures.append("bed 2's participant received %d samples of %s (beds %s)" % (s["samples"], topic, s["beds"]))
        allb = results["bed2_all_beds"]["streams"]
        for topic, s in allb.items():
            if s["created"] or s["samples"]:
                failures.append("bed 2's participant could subscribe to every bed's %s (%d samples)" % (topic, s["samples"]))
        if bed not in mon["rehab/emg/frames"]["beds"]:
            failures.append("the monitor saw no EMG of bed %s" % bed)
        print("bed 2 participant: own partition %d streams, 0 samples of bed 1; every-bed subscription refused on %d "
              "of %d streams" % (len(own), sum(1 for s in allb.values() if not s["created"]), len(allb)))
    if failures:
        raise TestFailure("\n  ".join(failures))


def main():
    sys.stdout.reconfigure(line_buffering=True)
    require_root("netns_test.py")
    args = parse_args()
    try:
        {"session": test_session, "link-cut": test_link_cut, "security": test_security,
         "clinic": test_clinic, "remote-tcp": test_remote_tcp}[args.test](args)
    except (TestFailure, NetnsError, failsafe.TestFailure) as e:
        print("FAIL: %s" % e)
        return 1
    print("PASS")
    return 0


if __name__ == "__main__":
    sys.exit(main())
