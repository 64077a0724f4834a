#!/usr/bin/env python3
"""console.stalled_client: viewers on /ws watch a live session's bed; after 8 s two of them stop
reading for STALL_SECONDS (default 20), each a plain-socket client with a 4 KiB receive buffer that
stops calling recv (its TCP window closes, and what the console sends it waits first in the kernel's
buffers of the connection, then in the console's queue of that viewer), then read again for 15 s:
  stalled  keeps sending an unsolicited pong every 2 s meanwhile (alive, as behind a slow link), so
           the console's idle timeout does not end it and its queue overflows;
  silent   sends nothing meanwhile.
A third viewer reads all along.

Measured and printed:
  - the console's RSS (/proc/PID/status VmRSS) before, during (its maximum) and after the stall;
  - the steady viewer's message rate during the stall against before it, and its longest silence;
  - each command-stream service's deadline-miss count (aan_coordinator, stimulator_bridge,
    robot_bridge: the cumulative `deadline_misses` of their heartbeats in the bed's recording, read
    with `rehab export`) over the stall, and over a window as long before it, with the longest
    loop period any service of the bed reported (a host stall);
  - what each stalled viewer got when it read again: `dropped` notices (their counts), or the
    console closing it, and the accounting of what it missed against what it was told.
Fails when the RSS grew by more than 64 MB, the steady viewer got nothing for more than 2 s, a
command-stream service counted a deadline miss during the stall (a run the host's own stalls
disturbed is repeated, at most 3 runs), a stalled viewer got neither a `dropped`
notice nor a close although more was due to it than the queue and its kernel buffers hold, or lost
more messages than it was told of.

usage: stall_test.py BIN SRC [STALL_SECONDS]"""
import json
import os
import subprocess
import sys
import threading
import time

import console_session as cs

# 20 s: on loopback the kernel's buffers of one connection took ~1.4 MB (the console's send buffer grows
# to it while the viewer still reads), i.e. ~10 s of a bed's display messages, before the console's
# own queue (512 messages) fills at all; 10 s would often never reach the queue.
STALL_S = float(sys.argv[3]) if len(sys.argv) > 3 else 20.0
BEFORE_S = 8.0          # reading normally before the stall (the first 2 s are not counted)
AFTER_S = 15.0          # reading again after it
RSS_LIMIT_MB = 64.0
SILENCE_LIMIT_S = 2.0
COMMAND_SERVICES = ("aan_coordinator", "stimulator_bridge", "robot_bridge")
STARVED_RATE = 50.0     # messages/s of the steady viewer before the stall below which the run is disturbed
STARVED = float("inf")  # a run's "host stall" when the console was starved


class Viewer(threading.Thread):
    """Reads /ws and keeps (monotonic time, message) of every message; `stall` (start, seconds)
    makes it stop reading for that long."""

    def __init__(self, name, console, token, bed, rcvbuf=None, stall=None, keepalive=True):
        super().__init__(daemon=True)
        self.name_ = name
        self.ws = cs.ws_connect(console.host, console.port, "/ws", "rehab.console.v1", token=token, rcvbuf=rcvbuf)
        self.bed = bed
        self.stall = stall
        self.messages = []  # (t, type, topic or None, payload dict)
        self.closed = None
        self.error = None
        self.stop = False
        self.resumed_at = None
        self.bytes = 0
        self.keepalive = keepalive
        self.pongs = 0

    def run(self):
        try:
            self.ws.send_text({"type": "watch", "bed": self.bed})
            while not self.stop:
                if self.stall and self.resumed_at is None and time.monotonic() >= self.stall[0]:
                    # Reads nothing, but stays alive as a viewer behind a slow link would: an
                    # unsolicited pong every 2 s (RFC 6455 5.5.3), so the console's idle timeout
                    # (no frame from the viewer) does not end the connection first.
                    while time.monotonic() < self.stall[0] + self.stall[1]:
                        if self.keepalive:
                            self.ws._send(0xA, b"alive")
                            self.pongs += 1
                        time.sleep(min(2.0, max(0.0, self.stall[0] + self.stall[1] - time.monotonic())))
                    self.resumed_at = time.monotonic()
                try:
                    op, data = self.ws.recv()
                except TimeoutError:
                    continue
                t = time.monotonic()
                self.bytes += len(data)
                if op != 1:
                    self.messages.append((t, "binary", None, None))
                    continue
                m = json.loads(data)
                self.messages.append((t, m.get("type"), m.get("topic"), m))
        except cs.WsClosed as e:
            self.closed = (time.monotonic(), e.code, e.reason)
        except ConnectionResetError:
            self.closed = (time.monotonic(), None, "TCP connection reset by the console, no close frame")
        except Exception as e:  # noqa: BLE001 (reported, never hidden)
            self.error = "%s: %s" % (type(e).__name__, e)

    def between(self, a, b):
        return [m for m in self.messages if a <= m[0] < b]


def in_flight_bytes(console_port, client_port):
    """Bytes of one connection waiting in the kernel (`ss`): the console socket's send queue plus
    the client socket's receive queue."""
    out = subprocess.run(["ss", "-tnH", "state", "established"], stdout=subprocess.PIPE, text=True, timeout=10).stdout
    total = 0
    for line in out.splitlines():
        f = line.split()
        if len(f) < 4:
            continue
        local, peer = f[2].rsplit(":", 1)[1], f[3].rsplit(":", 1)[1]
        if local == str(console_port) and peer == str(client_port):
            total += int(f[1])  # Send-Q of the console's socket
        elif local == str(client_port) and peer == str(console_port):
            total += int(f[0])  # Recv-Q of the client's socket
    return total


def rate(msgs, seconds):
    return len(msgs) / seconds if seconds > 0 else float("nan")


def longest_silence(msgs, a, b):
    times = [a] + [m[0] for m in msgs] + [b]
    return max(y - x for x, y in zip(times, times[1:]))


def window_misses(heartbeats, t0_ns, t1_ns):
    """{service: rise of its cumulative deadline_misses from its last heartbeat stamped before t0
    to its last one stamped by t1} (None without a heartbeat on both sides)."""
    out = {}
    for svc in COMMAND_SERVICES:
        hb = sorted((h for h in heartbeats if h["service"] == svc), key=lambda h: h["source_timestamp_ns"])
        first = [h for h in hb if h["source_timestamp_ns"] <= t0_ns][-1:]
        last = [h for h in hb if t0_ns < h["source_timestamp_ns"] <= t1_ns][-1:]
        out[svc] = (last[0]["deadline_misses"] - first[0]["deadline_misses"]) if first and last else None
    return out


def longest_loop_ms(heartbeats, t0_ns, t1_ns):
    """The longest loop period any service of the bed reported in [t0, t1] (evidence of a host stall:
    50 ms or more is long enough on its own to miss a bridge's command deadline)."""
    return max((h["loop_period_max_ms"] for h in heartbeats if t0_ns <= h["source_timestamp_ns"] <= t1_ns), default=0.0)


def run_once(attempt):
    """One run; returns (failures, the session's own failures (a fault, a deadline miss), the
    longest loop period any service of the bed reported over the run, the run's folder)."""
    bed = cs.Bed("stall", offset=attempt)
    users = os.path.join(bed.folder, "users.json")
    cs.add_user(users, "sam", "therapist", "sam-pass-1", [bed.bed])
    cs.add_user(users, "olga", "observer", "olga-pass-1", [bed.bed])
    console = None
    console_alive = None
    failures = []
    session_failures = []  # the session's own: judged with the host's stalls (main)
    host_stall_ms = 0.0
    rss = []  # (monotonic time, kB)
    in_flight = {"stalled": 0, "silent": 0}  # the most bytes of a stalled connection waiting in the kernel
    steady = stalled = silent = None
    try:
        bed.start()
        console = cs.Console(bed, role="therapist", users=users)
        console.wait_ready()
        print(console.ready_line)
        t_sam = cs.login(console.host, console.port, "sam", "sam-pass-1")
        t_olga = cs.login(console.host, console.port, "olga", "olga-pass-1")
        t0 = time.monotonic()
        stall_at = t0 + BEFORE_S
        resume_at = stall_at + STALL_S
        end_at = resume_at + AFTER_S
        # The wall clock of the window's edges, for the heartbeats' source timestamps.
        wall = lambda t: time.time_ns() + int((t - time.monotonic()) * 1e9)
        steady = Viewer("steady", console, t_olga, bed.bed)
        stalled = Viewer("stalled", console, t_sam, bed.bed, rcvbuf=4096, stall=(stall_at, STALL_S))
        silent = Viewer("silent", console, t_sam, bed.bed, rcvbuf=4096, stall=(stall_at, STALL_S), keepalive=False)
        for v in (steady, stalled, silent):
            v.start()
        window_ns = {"before": (wall(t0), wall(stall_at)), "stall": (wall(stall_at), wall(resume_at)),
                     "after": (wall(resume_at), wall(end_at)), "t0": wall(t0), "end": wall(end_at)}
        while time.monotonic() < end_at:
            kb = console.rss_kb()
            if kb is None:
                failures.append("the console exited during the test (code %s):\n%s" %
                                (console.proc.poll(), console.out.tail()))
                break
            rss.append((time.monotonic(), kb))
            if stall_at + 1 <= time.monotonic() < resume_at:
                for v in (stalled, silent):
                    try:
                        port = v.ws.sock.getsockname()[1]
                    except OSError:
                        continue
                    in_flight[v.name_] = max(in_flight[v.name_], in_flight_bytes(console.port, port))
            time.sleep(0.25)
        for v in (steady, stalled, silent):
            v.stop = True
        for v in (steady, stalled, silent):
            v.join(5)
        console_alive = console.proc.poll() is None
    finally:
        for v in (steady, stalled, silent):
            if v:
                v.ws.close()
        rc_console = console.stop() if console else None
        recording = bed.stop()

    # --- the console's memory ---------------------------------------------------------------------
    before_kb = [kb for t, kb in rss if t0 + 2 <= t < stall_at]
    during_kb = [kb for t, kb in rss if stall_at <= t < resume_at]
    after_kb = [kb for t, kb in rss if t >= resume_at]
    if before_kb and during_kb:
        base = sorted(before_kb)[len(before_kb) // 2]
        peak = max(during_kb + after_kb)
        last = (after_kb or during_kb)[-1]
        print("console RSS: before %.1f MB, during the stall max %.1f MB, after %.1f MB (peak growth %+.1f MB; "
              "limit %.0f MB)" % (base / 1024, max(during_kb) / 1024, last / 1024, (peak - base) / 1024, RSS_LIMIT_MB))
        if (peak - base) / 1024 > RSS_LIMIT_MB:
            failures.append("the console's RSS grew by %.1f MB while one viewer stalled (limit %.0f MB)" %
                            ((peak - base) / 1024, RSS_LIMIT_MB))
    else:
        failures.append("the console's RSS could not be sampled through the stall")

    # --- the other viewer -----------------------------------------------------------------------
    if steady.error:
        failures.append("the steady viewer: %s" % steady.error)
    if steady.closed:
        failures.append("the steady viewer was closed by the console (code %s, %r)" % steady.closed[1:])
    pre = steady.between(t0 + 2, stall_at)
    during = steady.between(stall_at, resume_at)
    r_pre, r_during = rate(pre, stall_at - t0 - 2), rate(during, STALL_S)
    silence = longest_silence(during, stall_at, resume_at)
    kinds = {}
    for m in during:
        kinds[m[1]] = kinds.get(m[1], 0) + 1
    print("steady viewer: %.1f messages/s before, %.1f during the stall (ratio %.2f); longest silence during the "
          "stall %.2f s (limit %.0f s); during it by type: %s" %
          (r_pre, r_during, r_during / r_pre if r_pre else float("nan"), silence, SILENCE_LIMIT_S,
           ", ".join("%s %d" % kv for kv in sorted(kinds.items()))))
    if silence > SILENCE_LIMIT_S:
        failures.append("the steady viewer got nothing for %.2f s during the other's stall" % silence)
    if not any(m[1] == "sample" for m in during):
        failures.append("the steady viewer got no sample of its bed during the other's stall")
    phases = [m[3]["data"].get("phase") for m in steady.messages if m[1] == "sample" and m[2] == "rehab/session/state"]
    bad = sorted({p for p in phases if p in ("PHASE_FAULTED", "PHASE_ESTOPPED")})
    print("session phases the steady viewer saw: %s" % ", ".join(sorted({str(p) for p in phases})))
    if r_pre < STARVED_RATE:
        # A live bed gives a watching viewer some 250-370 messages a second; a console that passes on
        # a few has been starved of CPU (the beds' services are SCHED_FIFO; other beds on this host).
        session_failures.append("the console was starved: the steady viewer got %.1f messages/s before the stall "
                                "(a live bed gives ~300)" % r_pre)
        host_stall_ms = max(host_stall_ms, STARVED)
    if bad:
        # Not judged: on this shared 2-core machine a bed faults on its own now and then (the
        # coordinator's 60 ms bound on its EMG features), with or without a console; the command
        # streams' deadlines below are what a stalled viewer must not disturb.
        print("note: the session went to %s during the test (the bed's watchdog lines follow below)" % ", ".join(bad))

    # --- the stalled viewers ----------------------------------------------------------------------
    # What each missed must be what it was told it missed: every viewer watches the same bed from
    # the same moment, so the steady one's count is what a stalled one was sent.
    counted = lambda v: [m for m in v.messages if m[1] != "dropped" and t0 + 1 <= m[0] < end_at]
    steady_n = len(counted(steady))
    for label, v in (("stalled viewer (pongs every 2 s while it reads nothing)", stalled),
                     ("silent stalled viewer (sends nothing while it reads nothing)", silent)):
        if v.error:
            failures.append("the %s: %s" % (label, v.error))
        s_pre = v.between(t0 + 2, stall_at)
        after = [m for m in v.messages if v.resumed_at and m[0] >= v.resumed_at]
        dropped = [m[3] for m in after if m[1] == "dropped"]
        print("%s: %.1f messages/s before the stall; after reading again: %d messages in %.1f s, %d `dropped` notices "
              "(counts %s, last total %s)%s" %
              (label, rate(s_pre, stall_at - t0 - 2), len(after), AFTER_S, len(dropped),
               "+".join(str(d.get("count")) for d in dropped[:12]) + ("+..." if len(dropped) > 12 else ""),
               dropped[-1].get("total") if dropped else "-",
               "; then closed by the console (%s%s), seen %.2f s after it read again" %
               ("code %s, " % v.closed[1] if v.closed[1] is not None else "", v.closed[2], v.closed[0] - v.resumed_at)
               if v.closed and v.resumed_at else ""))
        samples_after = [m for m in after if m[1] == "sample" and m[3].get("t_ns")]
        if samples_after:
            ages = [(m[0], (wall(m[0]) - int(m[3]["t_ns"])) / 1e6) for m in samples_after]
            fresh = next((t for t, age in ages if age < 1000), None)
            print("  the first sample it read again was %.0f ms old; samples less than 1 s old again %s" %
                  (ages[0][1], "%.2f s after it read again" % (fresh - v.resumed_at) if fresh else "never"))
        for d in dropped:
            if not isinstance(d.get("count"), int) or d["count"] <= 0 or not isinstance(d.get("total"), int):
                failures.append("the %s: malformed `dropped` notice: %s" % (label, json.dumps(d)))
                break
        if len(dropped) >= 2 and any(b.get("total", 0) < a.get("total", 0) for a, b in zip(dropped, dropped[1:])):
            failures.append("the %s: `dropped` totals decrease: %s" % (label, [d.get("total") for d in dropped]))
        v_n = len(counted(v))
        told = dropped[-1]["total"] if dropped and isinstance(dropped[-1].get("total"), int) else 0
        tolerance = 20 + steady_n // 20
        if not v.closed:
            print("  accounting: the steady viewer received %d messages, this one %d (%d fewer); the notices' total %d "
                  "(tolerance %d)" % (steady_n, v_n, steady_n - v_n, told, tolerance))
            if steady_n - v_n > told + tolerance:
                failures.append("the %s lost %d messages but was told of %d" % (label, steady_n - v_n, told))
        # A notice was due when the stall produced more than the console's queue (512 display
        # messages) and the kernel's buffers of the connection (at most in_flight bytes) could hold.
        avg = v.bytes / max(1, len(v.messages))
        capacity = 512 + in_flight[v.name_] / max(avg, 1.0)
        print("  during the stall: %d messages were due to it (the steady viewer's count); the console's queue and the "
              "connection's kernel buffers (at most %d bytes seen waiting, %.0f bytes a message) hold about %.0f" %
              (len(during), in_flight[v.name_], avg, capacity))
        if not dropped and not v.closed and len(during) > 1.2 * capacity:
            failures.append("the %s got no `dropped` notice and was not closed when it read again, although %d messages "
                            "were due to it during the stall (room for about %.0f)" % (label, len(during), capacity))
        elif not dropped and not v.closed:
            print("  (no notice due: the stall produced no more than the queue and the buffers hold)")
    for line in console.out.text().splitlines():
        if "disconnected" in line or "stalled" in line:
            print("  console: " + line.strip())

    # --- the command streams ----------------------------------------------------------------------
    if not recording or not os.path.exists(recording):
        failures.append("no recording named by the launcher (deadline misses cannot be read)")
    else:
        hb = cs.rehab_it.export(recording, "rehab/health/heartbeat")
        # Over the test's own time (from the baseline window to the end), not the services' start.
        host_stall_ms = max(host_stall_ms, longest_loop_ms(hb, window_ns["t0"], window_ns["end"]))
        w_stall = window_misses(hb, window_ns["stall"][0], window_ns["stall"][1] + 1_000_000_000)
        w_before = window_misses(hb, *window_ns["before"])
        fmt = lambda w: ", ".join("%s %s" % (s, "-" if w[s] is None else w[s]) for s in COMMAND_SERVICES)
        w_after = window_misses(hb, window_ns["after"][0] + 1_000_000_000, window_ns["after"][1])
        print("deadline misses (heartbeats in the recording): in the %.0f s before the stall %s; during the stall "
              "(and 1 s after) %s; after it %s" % (BEFORE_S, fmt(w_before), fmt(w_stall), fmt(w_after)))
        print("longest loop period of any service of the bed (50 ms or more: the host itself stalled): before the "
              "stall %.1f ms, during it %.1f ms, after it %.1f ms" %
              tuple(longest_loop_ms(hb, *window_ns[k]) for k in ("before", "stall", "after")))
        for line in bed.out.text().splitlines():
            if "watchdog" in line or "deadline missed" in line:
                print("  bed: " + line.strip())
        for s in COMMAND_SERVICES:
            if w_stall[s] is None:
                failures.append("no two heartbeats of %s in the recording during the stall" % s)
            elif w_stall[s] > 0:
                session_failures.append("%s counted %d deadline misses during the stall" % (s, w_stall[s]))
    if console_alive is False:
        failures.append("the console exited during the test")
    print("console exit code after SIGTERM: %s" % rc_console)
    if rc_console != 0:
        failures.append("the console did not exit cleanly on SIGTERM (exit code %s)" % rc_console)
    return failures, session_failures, host_stall_ms, bed.folder


def main():
    """A run whose command streams missed a deadline while the bed's heartbeats show the host itself
    stalled (a loop period of 50 ms or more: the bed's services run SCHED_FIFO, which a console
    cannot delay) is run again, at most 3 runs, as in tests/integration; every other failure fails
    at once."""
    sys.stdout.reconfigure(line_buffering=True)
    cs.require_console()
    attempts = 3
    for attempt in range(1, attempts + 1):
        print("run %d (load average %.1f)" % (attempt, os.getloadavg()[0]))
        failures, session_failures, stall_ms, folder = run_once(attempt)
        if not failures and not session_failures:
            print("PASS")
            return
        if stall_ms >= cs.rehab_it.STALL_MS and attempt < attempts and \
                (not failures or stall_ms == STARVED):
            print("note: run %d: %s; %s: running again\n" %
                  (attempt, "; ".join(session_failures + failures),
                   "the host starved the console" if stall_ms == STARVED else
                   "the bed's heartbeats show the host stalled (a loop period of %.0f ms)" % stall_ms))
            continue
        cs.fail("\n  ".join(failures + session_failures) +
                ("\n(the bed's longest loop period: %.0f ms)" % stall_ms if stall_ms != STARVED else "") +
                "\n(logs in %s)" % folder)


if __name__ == "__main__":
    try:
        main()
    except cs.Failure as e:
        cs.fail(str(e))
