#!/usr/bin/env python3
"""Integration test (not timed): in the recording of a short real session, every message of every
topic carries a non-zero source timestamp and a sequence number, strictly increasing per writer,
so latency can always be measured from a recording; and `rehab report` computes every per-hop
latency figure of a session (docs/latency.md) from it."""
import json
import os
import subprocess
import tempfile

import rehab_it as it

SCRIPT = ["voluntary", "relaxed"]
# Topics with several writers per bed, and the field naming the writer.
WRITER_FIELD = {"rehab/health/heartbeat": "service", "rehab/safety/events": "source",
                "rehab/safety/estop": "issuer", "rehab/session/control": "issuer"}
# Hops a session without an emergency stop must show in the report.
SESSION_HOPS = ["gateway->feature", "feature->fuzzy", "fuzzy->coordinator", "coordinator->stim",
                "coordinator->robot", "EMG sample->stim command"]


def main():
    session = json.load(open(os.path.join(it.HERE, "short_session.json")))
    session["repetitions"] = len(SCRIPT)
    tmp_session = os.path.join(tempfile.mkdtemp(prefix="rehab-it-ts-session-"), "session.json")
    json.dump(session, open(tmp_session, "w"))
    # A run the shared host stalled (a bridge then rightly misses its 50 ms deadline and the session
    # faults) is repeated, at most 3 runs, only with that evidence in its heartbeats.
    for run in range(1, 4):
        tmp, dep_file = it.make_deployment(SCRIPT, session_file=tmp_session, tag="-ts")
        domain, bed = it.unique_domain_and_bed(10 * run)
        proc = subprocess.run([it.REHAB, "launch", dep_file, "--domain", str(domain), "--bed", bed],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=240)
        open(os.path.join(tmp, "launch.log"), "w").write(proc.stdout)
        if proc.returncode == 0 and "session finished" in proc.stdout:
            break
        stall = it.host_stall_ms(it.recording_path(proc.stdout))
        if stall >= it.STALL_MS and run < 3:
            print("note: run %d did not finish during a host stall (a loop period of %.0f ms); running again" %
                  (run, stall))
            continue
        it.fail("the session did not finish (exit %d, log %s)" % (proc.returncode, os.path.join(tmp, "launch.log")))
    recording = it.recording_path(proc.stdout)
    if not recording:
        it.fail("no recording path printed")

    counts = {t: n for t, n in it.channel_counts(recording).items() if n > 0}
    if len(counts) < 15:
        it.fail("only %d topics have messages: %s" % (len(counts), sorted(counts)))
    for topic in sorted(counts):
        last = {}  # writer -> last sequence number
        for i, rec in enumerate(it.export_records(recording, topic)):
            m = rec["message"]
            where = "%s message %d" % (topic, i)
            ts = m.get("source_timestamp_ns")
            if not isinstance(ts, int) or ts <= 0:
                it.fail("%s: source_timestamp_ns is %r" % (where, ts))
            seq = m.get("sequence_number")
            if not isinstance(seq, int) or seq <= 0:
                it.fail("%s: sequence_number is %r" % (where, seq))
            # The writer as the recorder attributes it (one channel per writer), and the key.
            writer = (rec.get("writer"), m.get("bed_id"), m.get(WRITER_FIELD.get(topic, ""), ""))
            if not rec.get("writer"):
                it.fail("%s: no writer attributed to the sample" % where)
            if writer in last and seq <= last[writer]:
                it.fail("%s: sequence_number %d after %d from writer %s" % (where, seq, last[writer], writer))
            last[writer] = seq
        print("ok: %-26s %6d messages, %d writer(s), stamped and sequenced" % (topic, counts[topic], len(last)))

    out = os.path.join(tmp, "report")
    rep = subprocess.run([it.REHAB, "report", recording, "--out", out, "--quiet"],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if not os.path.exists(os.path.join(out, "latency.json")):
        it.fail("rehab report wrote no latency.json: " + rep.stdout[-2000:])
    hops = {h["hop"]: h["latency"] for h in json.load(open(os.path.join(out, "latency.json")))}
    for hop in SESSION_HOPS:
        lat = hops.get(hop)
        if not lat or lat["count"] == 0:
            it.fail("rehab report has no figures for %s" % hop)
        if not lat["p50_us"] > 0:
            it.fail("%s: p50 %r is not positive" % (hop, lat["p50_us"]))
        print("ok: report latency %-26s n=%d p50 %.1f us" % (hop, lat["count"], lat["p50_us"]))
    if "## Latency" not in open(os.path.join(out, "report.md")).read():
        it.fail("report.md has no Latency section")
    print("PASS")


if __name__ == "__main__":
    main()
