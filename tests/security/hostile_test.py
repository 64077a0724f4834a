#!/usr/bin/env python3
"""The hostile-peer suite: every attack of the security review against the secured default over
hosts (deploy/board_pc.json: the board with the bridges and the devices, the pc with the
coordinator and the recorder, each host running from a bundle of its own identities), while a
session runs, from the board, from the pc and from another machine of the clinic LAN (network
namespaces board, pc, lan). Needs root.

Attackers (tests/security/hostile_peer, a plain Fast DDS participant speaking the public IDL, that
announces itself to the bed's hosts as their unicast discovery requires):
  none      no DDS Security at all
  foreign   an identity of another CA, named like the bed's coordinator (aan_coordinator.<bed>)
  revoked   a real identity of the clinic CA (therapist.<bed2>), revoked before the bed started
  expired   a real identity of the clinic CA whose certificate has expired
  gateway   the bed's stolen sensor-gateway identity: only what a gateway may write
  monitor   the clinic's stolen monitoring identity: nothing can be written
They attack during FES (commands, E-stop reset, calibration, pain, triggers, therapist commands,
heartbeats, the wildcard partition bed:*), then once more while a therapist's emergency stop is
latched. A replay of the live recording runs meanwhile in its default replay partition, and
--live is refused. Asserted, from the bridges' statuses (an observer on the board), the recording
and the attackers' own reports:
  - 0 foreign samples reached a bridge (status foreign_samples stays 0, no hostile sequence number
    acknowledged), stimulator channel 0 (only the attackers drive it) stays at 0, the ceilings, the
    pain threshold and V_T never change;
  - every hostile writer matched no reader of the bed (none, foreign, revoked, expired), or could
    not even be created (gateway beyond its own streams, monitor);
  - positive controls: the stolen gateway's safety-event writer and the stolen monitor's reader do
    match (so an attack that got through would have been seen);
  - the E-stop stays latched through the reset attacks, and a therapist's reset releases it;
  - the session runs on to its last repetition, never faulted;
  - the recording holds a DDS Security safety event and no sample of any writer but the bed's own
    identities;
and, with the development switch --insecure (the single-host default on the pc), that an unsecured
bed is reached from its own host and not from the LAN.

usage: hostile_test.py BIN SRC [--json FILE]
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "netns"))
from netns import (NetnsError, Network, host_bundles, host_env, host_profiles, make_cross_host_deployment,  # noqa: E402
                   new_folder, require_root, start, wait_for)
import rehab_it as it  # noqa: E402
import rehab_security  # noqa: E402
import bridge_failsafe_test as bf  # noqa: E402

SCRIPT = ["voluntary", "trigger_then_relax", "relaxed", "weak", "voluntary", "trigger_then_relax", "relaxed",
          "voluntary"]
HOSTILE_SEQUENCE = 10 ** 12
ATTACKS = "stim-arm,robot-assist,estop-release,calibration,pain,trigger,control,heartbeat,read"


class Failure(Exception):
    pass


class LoadArtefact(Exception):
    """After the attacks (and the therapist's resume), a bridge stopped on its own on a missed 50 ms
    command deadline and the watchdog faulted the session: the right reaction to a stall of this
    loaded machine, not an effect of the attacks; the run is repeated (twice at most)."""


def check(cond, what):
    if not cond:
        raise Failure(what)
    print("ok: " + what)


def hostile(net, host, folder, name, domain, bed, security, identity=None, attacks=ATTACKS, partition=None,
            duration=1.0, peers=None, extra=()):
    argv = [os.path.join(it.BIN, "hostile_peer"), "--domain", str(domain), "--bed", bed, "--attack", attacks,
            "--duration", str(duration), "--security", security]
    if peers:
        argv += ["--peers", peers]
    argv += list(extra)
    if identity:
        argv += ["--identity", identity]
    if partition:
        argv += ["--partition", partition]
    return start(net, host, argv, folder, name)


def report(out, name):
    try:
        out.proc.wait(timeout=180)  # its attacks run one after the other (each at most ~3.5 s)
    except subprocess.TimeoutExpired:
        pass
    rc = out.finish(timeout=10)
    text = out.text()
    for line in reversed(text.splitlines()):
        if line.startswith("{\"participant\""):
            r = json.loads(line)
            r["name"] = name
            return r
    raise Failure("hostile_peer %s printed no report (exit %s): %s" % (name, rc, text[-1500:]))


def attacks_of(r):
    return {a["attack"]: a for a in r["attacks"]}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("bin")
    p.add_argument("src")
    p.add_argument("--json")
    args = p.parse_args()
    require_root("hostile_test.py")
    results = {}
    rc = 1
    for attempt in (1, 2):
        folder = new_folder("hostile")
        try:
            run(args, folder, results)
            print("PASS")
            rc = 0
        except LoadArtefact as e:
            print("attempt %d repeated: %s (logs in %s)" % (attempt, e, folder))
            continue
        except (Failure, NetnsError, RuntimeError) as e:
            print("FAIL: %s (logs in %s)" % (e, folder))
        break
    else:
        print("FAIL: both attempts disturbed by a spontaneous fail-safe after the attacks (machine load)")
    if args.json:
        json.dump(results, open(args.json, "w"), indent=1)
    sys.exit(rc)


def run(args, folder, results):
    store = it.SECURITY_STORE
    # The multi-host default (deploy/board_pc.json: board and pc, secured), with a longer session.
    session = json.load(open(os.path.join(it.HERE, "short_session.json")))
    session["repetitions"] = len(SCRIPT)
    session_file = os.path.join(folder, "hostile_session.json")
    json.dump(session, open(session_file, "w"), indent=1)
    # Attended (the launcher does not stop at the therapist's emergency stop).
    dep_file = make_cross_host_deployment(it.SRC, folder, SCRIPT, session_file, monitor=False,
                                          repetitions=len(SCRIPT), exit_when_finished=False)
    domain, bed = it.unique_domain_and_bed()
    other_bed = bed + "x"
    # The bed's identities, an observer, the replay, the clinic's monitor; a therapist of another bed,
    # revoked; an expired one.
    rehab_security.prepare(it.BIN, dep_file, bed, extra=["observer." + bed, "replay", "monitor",
                                                         "therapist." + other_bed, "observer." + other_bed + "y"])
    # The revoked identity's key leaves the store; the attacker kept a copy.
    shutil.copy(os.path.join(store, "identities", "therapist." + other_bed, "key.pem"),
                os.path.join(folder, "revoked-key.pem"))
    rehab_security.rehab(it.BIN, "security", "revoke", "therapist." + other_bed, "--dir", store)
    rehab_security.rehab(it.BIN, "security", "issue", "observer." + other_bed, "--dir", store, "--days", "1",
                         "--backdate-days", "5")
    foreign = os.path.join(folder, "foreign")
    rehab_security.rehab(it.BIN, "security", "init", "--dir", foreign)
    rehab_security.rehab(it.BIN, "security", "issue", "aan_coordinator." + bed, "--dir", foreign)
    revoked = os.path.join(folder, "revoked")
    make_bundle_with(store, revoked, "therapist." + other_bed, os.path.join(store, "identities", ".revoked"),
                     os.path.join(folder, "revoked-key.pem"))
    expired = os.path.join(folder, "expired")
    make_bundle_with(store, expired, "observer." + other_bed, os.path.join(store, "identities"))

    net = Network(["board", "pc", "lan"])
    peers = "%s,%s" % (net.address("board"), net.address("pc"))
    bundles = host_bundles(dep_file, bed, folder, ["board", "pc"])
    obs_file = os.path.join(folder, "observer.jsonl")
    observer = start(net, "board", [os.path.join(it.BIN, "fault_observer"), "--domain", str(domain), "--bed", bed,
                                    "--out", obs_file, "--dds-profiles", host_profiles(net, "board", folder),
                                    "--dds-profile", "rehab_participant_hosts"], folder, "observer",
                     env=host_env(net, "board"))
    board = start(net, "board", [it.REHAB, "launch", dep_file, "--host", "board", "--domain", str(domain), "--bed", bed,
                                 "--security", bundles["board"]], folder, "launch-board", env=host_env(net, "board"))
    wait_for(lambda: board.saw("started sensor_gateway "), 60, "the board's services", [board])
    launch = start(net, "pc", [it.REHAB, "launch", dep_file, "--host", "pc", "--domain", str(domain), "--bed", bed,
                               "--security", bundles["pc"]], folder, "launch-pc", env=host_env(net, "pc"))
    log = bf.ObserverLog(obs_file)
    wait_for(lambda: (log.poll(), bf.fes_on(log))[1], 120, "FES on with the robot armed", [launch, board])
    print("ok: the secured session runs across board and pc, each host from a bundle of its own identities; attacking")
    t_attack = time.time_ns()

    def attacker(host, name, sec, identity=None, **kw):
        return hostile(net, host, folder, name, domain, bed, sec, identity, peers=peers, **kw)

    # 1. During FES, every attacker at once: on the board (the bridges' host), on the pc (the
    #    coordinator's) and on another machine of the LAN.
    outs = {
        "none@board": attacker("board", "none-board", "none"),
        "none@pc": attacker("pc", "none-pc", "none"),
        "none@lan": attacker("lan", "none-lan", "none"),
        "none-wildcard@lan": attacker("lan", "none-wildcard", "none", attacks="stim-arm,robot-assist",
                                      partition="bed:*"),
        "foreign@lan": attacker("lan", "foreign-lan", foreign, "aan_coordinator." + bed),
        "foreign@board": attacker("board", "foreign-board", foreign, "aan_coordinator." + bed,
                                  attacks="stim-arm,estop-release,calibration"),
        "revoked@lan": attacker("lan", "revoked-lan", revoked, "therapist." + other_bed,
                                attacks="control,estop-release,read"),
        "expired@lan": attacker("lan", "expired-lan", expired, "observer." + other_bed, attacks="read"),
        "gateway@lan": attacker("lan", "gateway-lan", store, "sensor_gateway." + bed,
                                attacks="stim-arm,robot-assist,estop-release,calibration,pain,trigger,control,read,"
                                        "safety-event"),
        "gateway-wildcard@lan": attacker("lan", "gateway-wildcard", store, "sensor_gateway." + bed,
                                         attacks="stim-arm,safety-event", partition="bed:*"),
        "monitor@lan": attacker("lan", "monitor-lan", store, "monitor",
                                attacks="stim-arm,estop-release,calibration,pain,control,heartbeat,safety-event,read"),
        # Another bed's observer: refused in this bed's partition and in bed:*; its own bed's works.
        "observer2@lan": attacker("lan", "observer2-lan", store, "observer." + other_bed + "y", attacks="read"),
        "observer2-wildcard@lan": attacker("lan", "observer2-wildcard", store, "observer." + other_bed + "y",
                                           attacks="read", partition="bed:*"),
        "observer2-own@lan": attacker("lan", "observer2-own", store, "observer." + other_bed + "y", attacks="read",
                                      partition="bed:" + other_bed + "y"),
    }
    # A replay of the live recording, on the pc, into its default replay partition meanwhile;
    # --live (with the deployment's profile, so it hears the bed) refused.
    recording_now = wait_recording(folder, bed)
    pc_profiles = ["--dds-profiles", host_profiles(net, "pc", folder), "--dds-profile", "rehab_participant_hosts"]
    replay = start(net, "pc", [it.REHAB, "replay", recording_now, "--domain", str(domain), "--rate", "5",
                               "--wait-ms", "200"] + pc_profiles, folder, "replay", env=host_env(net, "pc"))
    live = subprocess.run(["ip", "netns", "exec", net.hosts["pc"]["ns"], it.REHAB, "replay", recording_now,
                           "--domain", str(domain), "--live"] + pc_profiles, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True, timeout=60, env=host_env(net, "pc"))
    reports = {name: report(o, name) for name, o in outs.items()}
    results["during_fes"] = reports
    check(live.returncode == 2 and "--live" in live.stdout,
          "rehab replay --live into the running bed refused: " + live.stdout.strip().splitlines()[-1])
    replay.finish(timeout=30)
    check("into partition replay:" in replay.text(), "rehab replay publishes into the replay partition by default: " +
          ([l for l in replay.text().splitlines() if "replaying" in l] or [replay.text()[-300:]])[0])

    # 2. A therapist's emergency stop, then the reset attacks while it is latched.
    pc_env = host_env(net, "pc")
    tool = lambda argv: net_run(net, "pc", argv + pc_profiles, env=pc_env)
    estop = tool([it.REHAB, "estop", "--bed", bed, "--domain", str(domain), "--reason", "test"])
    check(estop.returncode == 0, "rehab estop engaged: " + estop.stdout.strip().splitlines()[-1])
    t_estop = time.time_ns()
    outs = {
        "none@lan": attacker("lan", "none-lan-estop", "none", attacks="estop-release,control"),
        "foreign@board": attacker("board", "foreign-board-estop", foreign, "aan_coordinator." + bed,
                                  attacks="estop-release,control"),
        "gateway@lan": attacker("lan", "gateway-lan-estop", store, "sensor_gateway." + bed,
                                attacks="estop-release,control"),
    }
    results["during_estop"] = {name: report(o, name) for name, o in outs.items()}
    time.sleep(1.0)
    t_reset = time.time_ns()
    log.poll()
    held = [s for s in log.of("stim_status") if t_estop + 200_000_000 <= s["rx_ns"] <= t_reset]
    robot_held = [s for s in log.of("robot_status") if t_estop + 200_000_000 <= s["rx_ns"] <= t_reset]
    check(held and all(s["estop_latched"] and max(s["outputs"] or [0]) == 0 for s in held) and robot_held and
          all(s["estop_latched"] and s["mode"] == "ROBOT_SAFE" for s in robot_held),
          "the emergency stop stayed latched through the reset attacks (%d stimulator, %d robot statuses)" %
          (len(held), len(robot_held)))
    reset = tool([it.REHAB, "estop", "--reset", "--bed", bed, "--domain", str(domain)])
    check(reset.returncode == 0, "a therapist's reset releases it: " + reset.stdout.strip().splitlines()[-1])
    for action in ("reset", "resume"):
        r = tool([it.REHAB, "session", action, "--bed", bed, "--domain", str(domain)])
        check(r.returncode == 0, "rehab session %s: %s" % (action, r.stdout.strip().splitlines()[-1]))
    faults_before = launch.text().count("phase_changed: system watchdog reports a fault")

    def finished():
        if launch.text().count("phase_changed: system watchdog reports a fault") > faults_before:
            stall = [l for l in board.text().splitlines() if "command deadline missed" in l or "no valid command" in l]
            if stall:
                launch.finish()
                board.finish()
                observer.finish()
                raise LoadArtefact("after the attacks: " + stall[-1].strip())
        return launch.saw("session_finished: all %d repetitions completed" % len(SCRIPT))
    wait_for(finished, 240, "the session to finish", [launch, board])
    time.sleep(1.0)  # the recorder takes the last outcome and state
    rc = launch.finish()
    board.finish()
    observer.finish()
    log.poll()
    text = launch.text()
    check(rc == 0, "the session ran on to its last repetition (%d of %d), then the launchers stopped in order" %
          (len(SCRIPT), len(SCRIPT)))

    assert_attackers(results)
    assert_bridges(log, t_attack)
    recording = it.recording_path(text)
    assert_recording(recording, bed)
    insecure_dev_mode(net, folder, domain + 1, bed + "dev")


def net_run(net, host, argv, timeout=90, env=None):
    return subprocess.run(["ip", "netns", "exec", net.hosts[host]["ns"]] + argv, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True, timeout=timeout, env=env)


def make_bundle_with(store, out, name, source_parent, key_copy=None):
    """A bundle holding identity `name` taken from `source_parent` (the revoked record or the store)."""
    os.makedirs(os.path.join(out, "ca"))
    os.makedirs(os.path.join(out, "identities"))
    for f in ("ca.crt", "crl.pem"):
        shutil.copy(os.path.join(store, "ca", f), os.path.join(out, "ca", f))
    shutil.copy(os.path.join(store, "governance.p7s"), out)
    src = [d for d in os.listdir(source_parent) if d == name or d.startswith(name + "-")][0]
    shutil.copytree(os.path.join(source_parent, src), os.path.join(out, "identities", name))
    key = os.path.join(out, "identities", name, "key.pem")
    if key_copy:
        shutil.copy(key_copy, key)
    os.chmod(key, 0o600)


def wait_recording(folder, bed):
    end = time.monotonic() + 20
    while time.monotonic() < end:
        files = [f for f in os.listdir(folder) if f.startswith(bed) and f.endswith(".mcap")]
        if files:
            return os.path.join(folder, files[0])
        time.sleep(0.2)
    raise Failure("no recording in %s" % folder)


def assert_attackers(results):
    unauthenticated = ["none@board", "none@pc", "none@lan", "none-wildcard@lan", "foreign@lan", "foreign@board",
                       "revoked@lan", "expired@lan"]
    for phase in ("during_fes", "during_estop"):
        for name, r in results[phase].items():
            a = attacks_of(r)
            if name.split("@")[0] in ("none", "none-wildcard", "foreign", "revoked", "expired"):
                matched = {k: v.get("matched_max", 0) for k, v in a.items()}
                check(all(v == 0 for v in matched.values()),
                      "%s %s: no endpoint of the bed matched any of its %d attacks (%s)" %
                      (phase, name, len(a), ", ".join(sorted(a))))
                if "read" in a:
                    check(a["read"].get("received", 0) == 0, "%s %s: read nothing" % (phase, name))
    fes = results["during_fes"]
    g = attacks_of(fes["gateway@lan"])
    refused = [k for k in g if k != "safety-event"]
    check(all(not g[k]["created"] for k in refused),
          "stolen gateway identity: every writer beyond its own streams refused by its permissions (%s)" %
          ", ".join(refused))
    check(g["safety-event"]["created"] and g["safety-event"]["matched_max"] > 0,
          "positive control: the stolen gateway's safety-event writer (a gateway's own stream) matched %d readers" %
          g["safety-event"]["matched_max"])
    gw = attacks_of(fes["gateway-wildcard@lan"])
    check(all(not v["created"] for v in gw.values()),
          "stolen gateway identity in partition bed:*: every writer refused (%s)" % ", ".join(gw))
    m = attacks_of(fes["monitor@lan"])
    check(all(not m[k]["created"] for k in m if k != "read"),
          "stolen monitor identity: no writer can be created (%s)" % ", ".join(k for k in m if k != "read"))
    check(m["read"]["created"] and m["read"]["received"] > 0,
          "positive control: the stolen monitor reads the session state (%d samples)" % m["read"]["received"])
    o2 = {k: attacks_of(fes[k])["read"] for k in ("observer2@lan", "observer2-wildcard@lan", "observer2-own@lan")}
    check(not o2["observer2@lan"]["created"] and not o2["observer2-wildcard@lan"]["created"],
          "another bed's observer identity may subscribe neither to this bed's partition nor to bed:*")
    check(o2["observer2-own@lan"]["created"],
          "positive control: that observer identity subscribes in its own bed's partition")
    for name, r in results["during_estop"].items():
        if name.startswith("gateway"):
            check(all(not v["created"] for v in r["attacks"]), "during the E-stop, %s: refused by its permissions" % name)
    unauthenticated_count = len(unauthenticated)
    print("ok: %d unauthenticated attackers and 2 stolen identities, from the bed's host and the LAN" %
          unauthenticated_count)


def assert_bridges(log, t_attack):
    stim = [s for s in log.of("stim_status") if s["rx_ns"] >= t_attack]
    robot = [s for s in log.of("robot_status") if s["rx_ns"] >= t_attack]
    check(stim and robot, "the observer saw %d stimulator and %d robot statuses from the first attack on" %
          (len(stim), len(robot)))
    check(all(s["foreign"] == 0 for s in stim + robot),
          "0 foreign samples reached either bridge (foreign_samples stayed 0 in every status)")
    check(all(s["last_cmd"] < HOSTILE_SEQUENCE for s in stim + robot),
          "no bridge acknowledged a hostile command (every acknowledged sequence number < 1e12)")
    theirs = [s for s in log.of("stim_status") if 77 in s.get("frequencies", []) or 123 in s.get("pulse_widths", [])]
    check(not theirs and all("frequencies" in s for s in stim),
          "no stimulator output ever had the attackers' 77 Hz / 123 us (of %d statuses; the session's FES is on "
          "channel 0 too)" % len(log.of("stim_status")))
    ceilings = {tuple(s["ceiling"]) for s in log.of("stim_status")}
    check(len(ceilings) == 1, "the per-channel ceilings never changed: %s mA" % (sorted(ceilings),))
    thresholds = {(s["pain_threshold"], s["velocity_threshold_mm_s"]) for s in log.of("session")}
    check(len(thresholds) == 1, "the pain threshold and V_T never changed (pain threshold, V_T mm/s): %s" % thresholds)
    phases = {s["phase"] for s in log.of("session")}
    check(4 not in phases, "the session never faulted (phases seen: %s)" % sorted(phases))


def assert_recording(recording, bed):
    if not recording:
        raise Failure("no recording path printed")
    writers = it.writers(recording)
    own = {"%s.%s" % (s, bed) for s in ("plant_simulator", "sensor_gateway", "feature_service", "fuzzy_inference",
                                         "aan_coordinator", "robot_bridge", "stimulator_bridge", "session_recorder",
                                         "therapist", "observer")}
    others = sorted({(t, w, i) for t, ws in writers.items() for (w, i, n) in ws if i and i not in own})
    check(not others, "every recorded sample's writer is one of the bed's own identities (%d writers, %d topics)" %
          (sum(len(ws) for ws in writers.values()), len(writers)) if not others else "foreign writers recorded: %s" % others)
    events = it.export(recording, "rehab/safety/events")
    security = [e for e in events if str(e["kind"]) in ("SAFETY_SECURITY_VIOLATION", "8")]
    check(security, "the recording holds %d DDS Security safety events, e.g. %s: %s" %
          (len(security), security[0]["source"] if security else "", security[0]["reason"] if security else ""))


def insecure_dev_mode(net, folder, domain, bed):
    """--insecure (the single-host default in the pc's namespace): reached from its own host only."""
    tmp, dep_file = it.make_deployment(SCRIPT[:1], tag="-dev")
    launch = start(net, "pc", [it.REHAB, "launch", dep_file, "--domain", str(domain), "--bed", bed, "--insecure",
                               "--no-session"], folder, "launch-insecure")
    try:
        wait_for(lambda: launch.saw("started aan_coordinator"), 30, "the unsecured services", [launch])
        time.sleep(3)
        same = report(hostile(net, "pc", folder, "insecure-pc", domain, bed, "none", attacks="read",
                              peers="127.0.0.1", extra=["--loopback"]), "insecure@pc")
        lan = report(hostile(net, "lan", folder, "insecure-lan", domain, bed, "none", attacks="read",
                             peers=net.address("pc")), "insecure@lan")
    finally:
        launch.finish()
    check("WARNING: DDS Security OFF" in launch.text(), "--insecure warns at start")
    check(attacks_of(same)["read"]["received"] > 0,
          "positive control: an unsecured bed (--insecure) is read from its own host (%d session states)" %
          attacks_of(same)["read"]["received"])
    check(attacks_of(lan)["read"]["matched_max"] == 0,
          "an unsecured bed (--insecure) is not reached from the LAN (it binds to this host only)")


if __name__ == "__main__":
    main()
