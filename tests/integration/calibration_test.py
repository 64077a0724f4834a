#!/usr/bin/env python3
"""Integration test: calibration driven by the coordinator over DDS, in the single-host deployment
on a DDS domain and bed of its own.

1. Success: the session announces a 3 s EMG rest segment; the feature service computes the
   trigger threshold over exactly that segment and publishes it; the coordinator then raises the
   FES amplitude (20, then 26 mA) against the session's resistance until the simulated patient's
   leg reaches the end of the trajectory. Asserted from the recording: the rest result (threshold
   = mean + k SD, the announced segment, ~3000 samples) and the calibration record (every attempt,
   the calibrated amplitude, the ceiling); no repetition starts before the calibration succeeded;
   FES of the session is delivered at the calibrated amplitude (stimulator status, not the 30 mA
   of the configuration) and the stimulator bridge's ceiling of the FES channel is the calibrated
   amplitude; the simulated patient's tolerance is never exceeded.
2. Failure: the patient's tolerance (14 mA) is reached without the movement completing; the
   calibration fails with that reason, no repetition starts, FES never exceeds the tolerance and the
   FES channel's ceiling drops to 0; the unattended launch stops with exit status 1."""
import json
import os
import subprocess
import tempfile

import rehab_it as it

MOTOR_THRESHOLD_MA = 6.0  # deploy/sim/knee_extension_patient.json


def session_file(folder, repetitions, start, step, tolerance, timeout_s):
    s = json.load(open(os.path.join(it.HERE, "short_session.json")))
    s["name"] = "integration: calibration"
    s["repetitions"] = repetitions
    s["calibration"] = {"enabled": True, "rest_s": 3.0, "fes_amplitude_start_ma": start,
                        "fes_amplitude_step_ma": step, "fes_tolerance_ma": tolerance,
                        "fes_attempt_timeout_s": timeout_s}
    path = os.path.join(folder, "session.json")
    json.dump(s, open(path, "w"), indent=1)
    return path


def launch(script, session, offset, tag, expected, attempts=3):
    """Runs the deployment until its output holds `expected`. This machine is shared: when the whole
    host stalls for ~100 ms (CPU quota), the bridges rightly miss their 50 ms command deadline and the
    watchdog faults the session, or the simulated amplifier falls behind the wall clock and the EMG
    rest segment is rightly refused as too short. Such a run is repeated (at most `attempts` runs), but
    only with that evidence: some process reported a loop period of it.STALL_MS (50 ms) or more:
    late enough to miss a 50 ms deadline on its own."""
    for run in range(1, attempts + 1):
        tmp, dep_file = it.make_deployment(script, session, tag)
        domain, bed = it.unique_domain_and_bed(offset + 10 * run)
        proc = subprocess.run([it.REHAB, "launch", dep_file, "--domain", str(domain), "--bed", bed],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=240)
        open(os.path.join(tmp, "launch.log"), "w").write(proc.stdout)
        print("\n".join(proc.stdout.splitlines()[-8:]))
        recording = it.recording_path(proc.stdout)
        if not recording:
            it.fail("no recording path printed (log: %s)" % os.path.join(tmp, "launch.log"))
        stall = it.host_stall_ms(recording) if expected not in proc.stdout else 0.0
        if stall >= it.STALL_MS and run < attempts:
            print("note: run %d did not reach '%s' during a host stall (a loop period of %.0f ms); "
                  "running again" % (run, expected, stall))
            continue
        return proc, recording, tmp, bed


def ts(m):
    return m["source_timestamp_ns"]


def fes_outputs(statuses, after_ns=0, channel=0):
    return [s["outputs"][channel]["amplitude"] for s in statuses
            if ts(s) > after_ns and s["mode"] == "STIM_FES"]


def check_rest(recording):
    requests = it.export(recording, "rehab/calibration/rest_request")
    results = it.export(recording, "rehab/emg/rest_calibration")
    if len(requests) != 1 or len(results) != 1:
        it.fail("expected one rest request and one result, got %d and %d" % (len(requests), len(results)))
    req, res = requests[0], results[0]
    if not res["valid"]:
        it.fail("rest segment refused: " + res["reason"])
    if res["request_id"] != req["request_id"] or res["segment_start_ns"] != req["segment_start_ns"] or \
            res["segment_end_ns"] != req["segment_end_ns"]:
        it.fail("rest result %s does not answer the request %s" % (res, req))
    duration = (req["segment_end_ns"] - req["segment_start_ns"]) * 1e-9
    if abs(duration - 3.0) > 1e-6:
        it.fail("announced segment lasts %.6f s, expected 3 s" % duration)
    if not 2940 <= res["samples"] <= 3001:
        it.fail("rest statistics over %d samples, expected ~3000" % res["samples"])
    expected = res["mean_uv"] + res["k_sd"] * res["sd_uv"]
    if abs(res["threshold_uv"] - expected) > 1e-9 * expected or res["k_sd"] != 3.0:
        it.fail("threshold %r != mean + k SD %r" % (res["threshold_uv"], expected))
    print("ok: rest segment %d: threshold %.2f uV = mean %.2f + %.0f x SD %.2f over %d samples" % (
        res["request_id"], res["threshold_uv"], res["mean_uv"], res["k_sd"], res["sd_uv"], res["samples"]))
    return res


def check_truth(recording, tolerance_ma, stim):
    peak = max((m["true_pain"] for m in it.export(recording, "rehab/sim/truth")), default=0.0)
    worst = max([o["amplitude"] for s in stim for o in s["outputs"]] or [0.0])
    if worst > tolerance_ma + 1e-9:
        it.fail("stimulator output %.2f mA above the tolerance %.1f mA" % (worst, tolerance_ma))
    if peak >= 7.0:
        it.fail("the simulated patient felt stimulation above its tolerance (true pain %.1f)" % peak)
    print("ok: stimulation never above the tolerance %.1f mA (highest output %.2f mA)" % (tolerance_ma, worst))


def success():
    folder = tempfile.mkdtemp(prefix="rehab-it-calib-")
    session = session_file(folder, 2, 20.0, 6.0, 32.0, 6.0)
    proc, recording, tmp, bed = launch(["relaxed", "voluntary"], session, 0, "-calok", "session finished")
    if proc.returncode != 0 or "session finished" not in proc.stdout:
        it.fail("the calibrated session did not finish (exit %d, log %s)" % (proc.returncode, tmp))
    rest = check_rest(recording)

    records = it.export(recording, "rehab/session/calibration")
    final = records[-1] if records else None
    if not final or final["status"] != "CALIBRATION_SUCCEEDED":
        it.fail("calibration record: %s" % final)
    attempts = final["attempts"]
    amplitudes = [a["amplitude_ma"] for a in attempts]
    completed = [a["completed"] for a in attempts]
    if amplitudes != [20.0, 26.0] or completed != [False, True]:
        it.fail("attempts %s completed %s, expected 20 then 26 mA with only the last completing" % (
            amplitudes, completed))
    reached = [a["reached_position_m"] for a in attempts]
    if not (0.1 < reached[0] < 0.19 <= reached[1]):
        it.fail("reached positions %s: 20 mA should move the leg but not to 0.19 m, 26 mA reach it" % reached)
    if final["fes_amplitude_ma"] != 26.0 or final["amplitude_ceiling_ma"] != 26.0 or \
            final["fes_channels"] != [0]:
        it.fail("calibrated amplitude / ceiling / channels: %s" % final)
    if abs(final["emg_threshold_uv"] - rest["threshold_uv"]) > 1e-12 or not final["rest_valid"]:
        it.fail("the record's EMG threshold %r is not the feature service's %r" % (
            final["emg_threshold_uv"], rest["threshold_uv"]))
    for a in attempts:
        print("ok: attempt %d: %4.1f mA reached %5.1f mm in %.2f s, %s" % (
            a["attempt"], a["amplitude_ma"], a["reached_position_m"] * 1000, a["duration_s"],
            "completed" if a["completed"] else "not completed"))
    done_ns = ts(final)

    events = it.export(recording, "rehab/session/events")
    starts = [e for e in events if e["kind"] == "EVENT_REPETITION_STARTED"]
    if not starts or min(ts(e) for e in starts) < done_ns:
        it.fail("a repetition started before the calibration succeeded")
    if not any(e["kind"] == "EVENT_CALIBRATION" and "EMG trigger threshold" in e["text"] for e in events):
        it.fail("the audit trail does not hold the EMG threshold")
    print("ok: %d calibration events in the audit trail, repetitions only after it" % sum(
        e["kind"] == "EVENT_CALIBRATION" for e in events))

    finals = it.final_states(recording)
    if finals.get(1) != "FES Auto" or finals.get(2) != "Vol":
        it.fail("final states %s, expected 1: FES Auto, 2: Vol" % finals)
    stim = it.export(recording, "rehab/stim/status")
    session_fes = fes_outputs(stim, done_ns)
    if not session_fes or max(session_fes) != 26.0:
        it.fail("FES in the session peaked at %s mA, expected the calibrated 26 mA" % (
            max(session_fes) if session_fes else None))
    commands = [c for c in it.export(recording, "rehab/stim/command")
                if ts(c) > done_ns and c["mode"] == "STIM_FES"]
    if not commands or {c["channels"][0]["amplitude"] for c in commands} != {26.0}:
        it.fail("FES commands of the session are not all at 26 mA")
    ceilings = {s["amplitude_ceiling"][0] for s in stim if ts(s) > done_ns + 200_000_000}
    if ceilings != {26.0}:
        it.fail("stimulator ceiling of channel 0 after the calibration: %s, expected 26" % sorted(ceilings))
    print("ok: session FES at the calibrated 26 mA (%d commands), bridge ceiling 26 mA" % len(commands))
    check_truth(recording, 32.0, stim)
    check_report(recording, tmp, final)
    print("ok: " + it.independent_reader(recording, bed, tmp))


def check_report(recording, tmp, final):
    """`rehab report` shows the calibration: its status, the attempts and the amplitude."""
    out = os.path.join(tmp, "report")
    rep = subprocess.run([it.REHAB, "report", recording, "--out", out, "--quiet"],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if rep.returncode != 0:
        it.fail("rehab report failed: " + rep.stdout[-2000:])
    md = open(os.path.join(out, "report.md")).read()
    section = md[md.find("## Calibration"):md.find("## Latency")]
    wanted = ["### Calibration %d: CALIBRATION_SUCCEEDED" % final["calibration"],
              "Calibrated amplitude %.3f mA; FES channels' ceiling %.3f mA" % (final["fes_amplitude_ma"],
                                                                               final["amplitude_ceiling_ma"]),
              "trigger threshold %.3f uV" % final["emg_threshold_uv"]]
    wanted += ["| %d | %.3f | %.1f | %s |" % (a["attempt"], a["amplitude_ma"], a["reached_position_m"] * 1000,
                                              "true" if a["completed"] else "false") for a in final["attempts"]]
    missing = [w for w in wanted if w not in section]
    if missing:
        it.fail("report.md's calibration section lacks %s:\n%s" % (missing, section))
    saved = json.load(open(os.path.join(out, "calibration.json")))
    if not saved or saved[-1]["fes_amplitude_ma"] != final["fes_amplitude_ma"]:
        it.fail("calibration.json: %s" % saved)
    print("ok: rehab report shows the calibration (%d attempts, %.1f mA)" % (len(final["attempts"]),
                                                                           final["fes_amplitude_ma"]))


def failure():
    folder = tempfile.mkdtemp(prefix="rehab-it-calib-")
    session = session_file(folder, 2, 10.0, 4.0, 14.0, 4.0)
    proc, recording, tmp, _ = launch(["relaxed", "voluntary"], session, 1, "-calfail",
                                     "tolerance 14.0 mA was reached")
    if proc.returncode != 1 or "calibration failed" not in proc.stdout:
        it.fail("launch should stop with 1 after the failed calibration (exit %d, log %s)" % (
            proc.returncode, tmp))
    check_rest(recording)
    final = it.export(recording, "rehab/session/calibration")[-1]
    if final["status"] != "CALIBRATION_FAILED" or "tolerance 14.0 mA was reached" not in final["reason"]:
        it.fail("calibration record: %s" % final)
    amplitudes = [a["amplitude_ma"] for a in final["attempts"]]
    if amplitudes != [10.0, 14.0] or any(a["completed"] for a in final["attempts"]):
        it.fail("attempts %s" % final["attempts"])
    if final["fes_amplitude_ma"] != 0.0 or final["amplitude_ceiling_ma"] != 0.0:
        it.fail("a failed calibration must leave no amplitude and a 0 ceiling: %s" % final)
    print("ok: failed as it should: " + final["reason"])
    events = it.export(recording, "rehab/session/events")
    if any(e["kind"] == "EVENT_REPETITION_STARTED" for e in events):
        it.fail("a repetition started after the failed calibration")
    if it.export(recording, "rehab/session/outcome"):
        it.fail("outcomes recorded although no repetition ran")
    stim = it.export(recording, "rehab/stim/status")
    late = [s["amplitude_ceiling"][0] for s in stim if ts(s) > ts(final) + 200_000_000]
    if not late or set(late) != {0.0}:
        it.fail("ceiling of channel 0 after the failure: %s" % sorted(set(late)))
    print("ok: no repetition, FES channel ceiling 0 after the failure")
    check_truth(recording, 14.0, stim)


def main():
    shm_before = it.shm_files()
    success()
    failure()
    it.assert_no_shm_left(shm_before)
    print("PASS")


if __name__ == "__main__":
    main()
