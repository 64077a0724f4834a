#!/usr/bin/env python3
"""A service frozen longer than its participant lease (3 s with DDS Security; SIGSTOP 4 s, then SIGCONT):
- with --restart-after-freeze (what the launcher gives the services it restarts) it stops in order
  and exits with status 75, naming the freeze, so that it is restarted with a fresh participant;
- without it, it keeps running (and re-announces its endpoints);
- a freeze shorter than the lease (0.3 s) changes nothing, with the flag.
Then, through the launcher, a frozen robot bridge (restart on-failure) is restarted and the launcher
says it asked for it."""
import os
import signal
import subprocess
import time

import rehab_it as it

CONFIG = os.path.join(it.DEPLOY, "fuzzy", "pain_model.json")
FREEZE_S = 4.0  # longer than the participant lease, 3 s with DDS Security (dds.cpp)


def start(flags, domain, bed):
    return subprocess.Popen([os.path.join(it.BIN, "fuzzy_inference"), "--config", CONFIG, "--domain", str(domain),
                             "--bed", bed] + flags, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def freeze(proc, seconds, then_wait_s):
    time.sleep(2.0)  # running, heartbeats flowing
    proc.send_signal(signal.SIGSTOP)
    time.sleep(seconds)
    proc.send_signal(signal.SIGCONT)
    try:
        return proc.wait(timeout=then_wait_s)
    except subprocess.TimeoutExpired:
        return None


def stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    return proc.communicate(timeout=30)[0]


def main():
    domain, bed = it.unique_domain_and_bed(60)
    it.rehab_security.rehab(it.BIN, "security", "init", "--dir", it.SECURITY_STORE)
    it.rehab_security.rehab(it.BIN, "security", "issue",
                            ",".join("fuzzy_inference.%s%s" % (bed, suffix) for suffix in ("", "_b", "_c")),
                            "--dir", it.SECURITY_STORE)
    proc = start(["--restart-after-freeze"], domain, bed)
    rc = freeze(proc, FREEZE_S, 10)
    out = stop(proc)
    if rc != 75:
        it.fail("with --restart-after-freeze, a %.0f s freeze: exit %s, expected 75:\n%s" % (FREEZE_S, rc, out[-2000:]))
    if "frozen longer than the participant lease" not in out or "stopped after" not in out:
        it.fail("the exit after a freeze does not say why or did not stop in order:\n" + out[-2000:])
    print("ok: frozen %.0f s with --restart-after-freeze: exit 75, '%s'" % (FREEZE_S,
          [l for l in out.splitlines() if "frozen longer" in l][0].split("error ")[-1]))

    proc = start([], domain, bed + "_b")
    rc = freeze(proc, FREEZE_S, 3)
    out = stop(proc)
    if rc is not None:
        it.fail("without the flag a frozen service must keep running; it exited %s:\n%s" % (rc, out[-2000:]))
    if "re-announcing endpoints" not in out:
        it.fail("without the flag the frozen service should re-announce its endpoints:\n" + out[-2000:])
    print("ok: frozen %.0f s without the flag: still running, endpoints re-announced" % FREEZE_S)

    proc = start(["--restart-after-freeze"], domain, bed + "_c")
    rc = freeze(proc, 0.3, 3)
    out = stop(proc)
    if rc is not None:
        it.fail("a 0.3 s freeze (shorter than the 3 s lease) must change nothing; exit %s:\n%s" % (rc, out[-2000:]))
    print("ok: frozen 0.3 s with the flag: still running")

    # Through the launcher: the robot bridge (restart on-failure) frozen longer than the lease is restarted.
    tmp, dep_file = it.make_deployment(["voluntary"] * 4)
    d2, bed2 = it.unique_domain_and_bed(61)
    launch = subprocess.Popen([it.REHAB, "launch", dep_file, "--domain", str(d2), "--bed", bed2, "--no-session"],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    lines = []
    pid = None
    end = time.monotonic() + 60
    for line in launch.stdout:
        lines.append(line.rstrip("\n"))
        if "started robot_bridge (pid " in line:
            pid = int(line.split("(pid ")[1].split(")")[0])
        if "robot_bridge" in line and "running:" in line:
            break
        if time.monotonic() > end:
            break
    if pid is None:
        os.killpg(launch.pid, signal.SIGKILL)
        it.fail("the robot bridge did not start:\n" + "\n".join(lines[-20:]))
    time.sleep(2.0)
    os.kill(pid, signal.SIGSTOP)
    time.sleep(FREEZE_S)
    os.kill(pid, signal.SIGCONT)
    restarted = False
    end = time.monotonic() + 20
    for line in launch.stdout:
        lines.append(line.rstrip("\n"))
        if "robot_bridge exited with status 75 (it asked to be restarted); restarting" in line:
            restarted = True
        if restarted and "started robot_bridge (pid " in line:
            break
        if time.monotonic() > end:
            break
    os.killpg(launch.pid, signal.SIGINT)
    rest = launch.communicate(timeout=60)[0]
    if not restarted:
        it.fail("the launcher did not restart the frozen robot bridge:\n" + "\n".join(lines[-30:]) + rest[-1500:])
    print("ok: through the launcher, the robot bridge frozen 2 s exited 75 and was restarted")
    print("PASS")


if __name__ == "__main__":
    main()
