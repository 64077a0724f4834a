#!/usr/bin/env python3
"""Fault test (issue 8): the session recorder is killed with SIGKILL mid-session. Its file then
reads up to at most 1 s before the kill; `rehab record recover` makes it whole, and the recovered
file passes the independent reader (@mcap/core + @foxglove/omgidl-serialization)."""
import os
import re
import signal
import subprocess
import threading
import time

import rehab_it as it


def main():
    tmp, dep_file = it.make_deployment(["voluntary"] * 4)
    domain, bed = it.unique_domain_and_bed(7)
    proc = subprocess.Popen([it.REHAB, "launch", dep_file, "--domain", str(domain), "--bed", bed],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    lines, pids = [], {}
    running = threading.Event()
    path = {}

    def reader():
        for line in proc.stdout:
            lines.append(line.rstrip("\n"))
            m = re.search(r"started (\S+) \(pid (\d+)\)", line)
            if m:
                pids[m.group(1)] = int(m.group(2))
            m = re.search(r"recording \d+ topics of bed \S+ to (\S+)", line)
            if m and "file" not in path:  # the first recorder's file, not its restart's
                path["file"] = m.group(1)
            if "repetition_started: repetition 2 of" in line:
                running.set()

    t = threading.Thread(target=reader, daemon=True)
    t.start()
    try:
        if not running.wait(90):
            it.fail("the session did not reach repetition 2:\n" + "\n".join(lines[-30:]))
        time.sleep(1.3)
        kill_ns = time.time_ns()
        os.kill(pids["session_recorder"], signal.SIGKILL)
        time.sleep(1.0)
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=60)
        t.join(5)
    recording = path.get("file")
    if not recording or not os.path.exists(recording):
        it.fail("no recording file found in the launcher output")
    info = subprocess.run([it.REHAB, "record", "info", recording], stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True).stdout
    if "INCOMPLETE" not in info:
        it.fail("a killed recorder's file should lack its summary/footer:\n" + info)
    recovered = os.path.join(tmp, "recovered.mcap")
    rec = subprocess.run([it.REHAB, "record", "recover", recording, "--out", recovered],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if rec.returncode != 0:
        it.fail("rehab record recover failed:\n" + rec.stdout)
    print(rec.stdout.strip())
    # Newest message on disk vs the kill: at most 1 s (the recorder flushes every 250 ms).
    last_ns = 0
    for topic in ("rehab/emg/frames", "rehab/robot/joint_state", "rehab/health/heartbeat"):
        out = subprocess.run([it.REHAB, "export", recovered, "--topic", topic, "--csv", "--quiet"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True).stdout.splitlines()
        if len(out) > 1:
            last_ns = max(last_ns, int(out[-1].split(",")[0]))
    lag_ms = (kill_ns - last_ns) / 1e6
    print("ok: newest recorded message %.0f ms before the kill" % lag_ms)
    if not 0 <= lag_ms <= 1000:
        it.fail("the killed recorder's file ends %.0f ms before the kill (allowed: 1000 ms)" % lag_ms)
    print("ok: " + it.independent_reader(recovered, bed, tmp))
    print("PASS")


if __name__ == "__main__":
    main()
