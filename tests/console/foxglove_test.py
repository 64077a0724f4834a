#!/usr/bin/env python3
"""console.foxglove: a live simulated session and a console with --foxglove beside it; Foxglove's
own client and OMG IDL decoder (foxglove_test.mjs) read /foxglove for SECONDS: every advertised
channel subscribed, every message decoded from the channel's schema; no token (or a wrong one)
refused with HTTP 401; a client's advertise + publish refused or ignored, and the session not
paused by it.

usage: foxglove_test.py BIN SRC [SECONDS]"""
import json
import os
import subprocess
import sys

import console_session as cs

SECONDS = float(sys.argv[3]) if len(sys.argv) > 3 else 15.0


def stats(console, token):
    status, _, body = cs.http_request(console.host, console.port, "GET", "/api/stats",
                                      headers={"Cookie": "rehab_console=" + token})
    return json.loads(body) if status == 200 else None


def main():
    sys.stdout.reconfigure(line_buffering=True)
    cs.require_console()
    bed = cs.Bed("fox")
    users = os.path.join(bed.folder, "users.json")
    cs.add_user(users, "fiona", "therapist", "fiona-pass-1", [bed.bed])
    console = None
    try:
        bed.start()
        console = cs.Console(bed, role="therapist", users=users, extra=["--foxglove"])
        console.wait_ready()
        print(console.ready_line)
        token = cs.login(console.host, console.port, "fiona", "fiona-pass-1")
        stats0 = stats(console, token)
        r = subprocess.run(["node", os.path.join(cs.HERE, "foxglove_test.mjs"), console.host, str(console.port), token,
                            bed.bed, str(SECONDS)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                           timeout=SECONDS + 120, cwd=cs.HERE)
        print(r.stdout.rstrip())
        stats1 = stats(console, token)
        if stats0 and stats1:
            print("the console's own counts over the run (GET /api/stats): %d DDS samples received, %d frames sent, "
                  "%d display messages dropped (all viewers)" % (stats1["samples"] - stats0["samples"],
                                                                 stats1["frames_sent"] - stats0["frames_sent"],
                                                                 stats1["dropped"] - stats0["dropped"]))
        alive = console.proc.poll() is None
        if not alive:
            print("the console exited (%s) during the run:\n%s" % (console.proc.returncode, console.out.tail()))
    finally:
        rc_console = console.stop() if console else None
        recording = bed.stop()
    print("console exit code after SIGTERM: %s; bed's recording %s" % (rc_console, recording))
    failures = []
    if r.returncode != 0:
        failures.append("the Foxglove client's checks failed (see above; console log: %s)" % console.out.log_path)
    result = [json.loads(l[len("RESULT "):]) for l in r.stdout.splitlines() if l.startswith("RESULT ")]
    if not result:
        failures.append("the Foxglove client printed no result")
    else:
        got = result[-1]["channels"]
        window = (int(result[-1]["t0_ms"] * 1e6), int(result[-1]["t1_ms"] * 1e6))
        # What the bed wrote meanwhile (its recording, by the samples' source time).
        recorded = {}
        if recording and os.path.exists(recording):
            for t in cs.LIVE_TOPICS:
                recorded[t] = sum(1 for m in cs.rehab_it.export(recording, t)
                                  if window[0] <= m.get("source_timestamp_ns", 0) <= window[1])
        print("live topics over the client's run: delivered over /foxglove / recorded by the bed (source time in the "
              "run)")
        for t in cs.LIVE_TOPICS:
            print("  %-26s %6d / %s" % (t, got.get(t, {}).get("count", 0), recorded.get(t, "?")))
        for t in cs.LIVE_TOPICS:
            if got.get(t, {}).get("count", 0) == 0:
                if recorded.get(t, 1) > 0:
                    failures.append("no message on /%s/%s, although the bed recorded %s of it meanwhile" %
                                    (bed.bed, t, recorded.get(t, "some")))
                else:
                    print("note: %s: nothing delivered, and the bed recorded nothing of it meanwhile either" % t)
        # Nothing of the client's publish attempt reached DDS: no SessionControl of the console's
        # (issuer "console:<user>@<host>") or the client's own ("foxglove-client") in the recording.
        if recording and os.path.exists(recording):
            controls = cs.rehab_it.export(recording, "rehab/session/control")
            foreign = [c for c in controls if c.get("issuer", "").startswith("console:") or
                       "foxglove" in c.get("issuer", "")]
            print("SessionControl in the recording: %d (issuers %s); of the console or the Foxglove client: %d" %
                  (len(controls), sorted({c.get("issuer", "") for c in controls}), len(foreign)))
            if foreign:
                failures.append("the recording holds %d SessionControl written for the Foxglove client's publish "
                                "attempt: %s" % (len(foreign), foreign[0]))
    if not alive:
        failures.append("the console exited during the run")
    if rc_console != 0:
        failures.append("the console did not exit cleanly on SIGTERM (exit code %s)" % rc_console)
    if failures:
        cs.fail("\n  ".join(failures) + "\n(logs in %s)" % bed.folder)
    print("PASS")


if __name__ == "__main__":
    try:
        main()
    except cs.Failure as e:
        cs.fail(str(e))
