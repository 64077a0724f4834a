"""A live simulated session with a console beside it, for the console's protocol and load tests
(foxglove_test.py, stall_test.py, remote_join_test.py, bench/console/console_bench.py).

The bed is deploy/single_host.json (tests/integration/rehab_it.py: absolute paths, a scripted
patient, a DDS domain and bed of its own, DDS Security from the test's own identity store) running
a session long enough for the test (the launcher does not end it: the test stops it with SIGINT,
and the launcher then names the recording). The console joins the bed as `therapist.<bed>` or
`observer.<bed>` (both issued in the store) with a credentials file of the test's users.

`prefix` runs a process elsewhere (e.g. ["ip", "netns", "exec", NS]); `ip netns exec` replaces
itself with the command, so the process id is the program's own (its /proc entries are read).

Also a minimal WebSocket client on plain sockets (RFC 6455), so that a test controls exactly when a
viewer reads."""
import base64
import http.client
import json
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "integration"))
import rehab_it  # noqa: E402  (reads BIN and SRC from argv[1], argv[2])

BIN = rehab_it.BIN
SRC = rehab_it.SRC
CONSOLE = os.path.join(BIN, "console")
SCRIPT = ["voluntary", "trigger_then_relax", "relaxed", "weak"]

# The streams a running session publishes all the time (the Foxglove test expects each).
LIVE_TOPICS = ("rehab/emg/frames", "rehab/emg/features", "rehab/pain/estimate", "rehab/session/state",
               "rehab/robot/joint_state", "rehab/stim/status", "rehab/robot/status", "rehab/health/heartbeat")


class Failure(Exception):
    pass


def fail(msg):
    rehab_it.fail(msg)


def require_console():
    if not os.access(CONSOLE, os.X_OK):
        fail("%s is missing (build the console: cmake --build BUILD --target console)" % CONSOLE)


class Output:
    """A process's stdout+stderr, collected line by line by a thread (and written to a log file)."""

    def __init__(self, proc, log_path):
        self.proc = proc
        self.lines = []
        self.lock = threading.Lock()
        self.changed = threading.Condition(self.lock)
        self.log = open(log_path, "w")
        self.log_path = log_path
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        for line in self.proc.stdout:
            self.log.write(line)
            self.log.flush()
            with self.lock:
                self.lines.append(line.rstrip("\n"))
                self.changed.notify_all()
        with self.lock:
            self.changed.notify_all()

    def text(self):
        with self.lock:
            return "\n".join(self.lines)

    def tail(self, n=30):
        with self.lock:
            return "\n".join(self.lines[-n:])

    def wait_for(self, pattern, timeout_s, what):
        """The first match of `pattern` (a regex) in a line; Failure when the process exits or the
        time is up first."""
        rx = re.compile(pattern)
        end = time.monotonic() + timeout_s
        seen = 0
        with self.lock:
            while True:
                for line in self.lines[seen:]:
                    m = rx.search(line)
                    if m:
                        return m
                seen = len(self.lines)
                left = end - time.monotonic()
                if left <= 0:
                    raise Failure("timed out after %.0f s waiting for %s; last output:\n%s" %
                                  (timeout_s, what, "\n".join(self.lines[-25:])))
                if self.proc.poll() is not None and not self.thread.is_alive():
                    raise Failure("%s exited (%s) while waiting for %s; last output:\n%s" %
                                  (os.path.basename(str(self.proc.args[-1] if self.proc.args else "?")),
                                   self.proc.returncode, what, "\n".join(self.lines[-25:])))
                self.changed.wait(min(left, 0.2))

    def close(self):
        self.thread.join(timeout=5)
        self.log.close()


def stop_process(proc, sig=signal.SIGTERM, timeout=30):
    """Signals one process we started (by its id) and waits; SIGKILL to it if it does not exit."""
    if proc.poll() is None:
        try:
            proc.send_signal(sig)
        except ProcessLookupError:
            pass
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    return proc.returncode


class Bed:
    """A running simulated session (rehab launch) of a bed of its own."""

    def __init__(self, tag, offset=0, repetitions=200, prefix=(), env=None, script=SCRIPT):
        self.domain, self.bed = rehab_it.unique_domain_and_bed(offset)
        self.bed = "%s%d_%d" % (tag, os.getpid(), offset)
        self.prefix = list(prefix)
        self.env = env
        session = json.load(open(os.path.join(rehab_it.HERE, "short_session.json")))
        session["repetitions"] = repetitions
        self.folder, self.dep_file = rehab_it.make_deployment(list(script), tag="-console-" + tag)
        session_file = os.path.join(self.folder, "session.json")
        json.dump(session, open(session_file, "w"))
        coord_file = os.path.join(self.folder, "coordinator.json")
        coord = json.load(open(coord_file))
        coord["session"] = session_file
        json.dump(coord, open(coord_file, "w"))
        rec_file = os.path.join(self.folder, "recorder.json")
        rec = json.load(open(rec_file))
        rec["metadata_files"] = [session_file]
        json.dump(rec, open(rec_file, "w"))
        dep = json.load(open(self.dep_file))
        dep["session"]["exit_when_finished"] = False
        dep["session"]["startup_timeout_s"] = 120
        json.dump(dep, open(self.dep_file, "w"), indent=1)
        # Every identity of the bed (its therapist station among them) and a read-only observer.
        self.store = rehab_it.rehab_security.prepare(BIN, self.dep_file, self.bed, extra=["observer." + self.bed])
        self.proc = None
        self.out = None
        self.recording = None

    def start(self, timeout_s=180):
        argv = self.prefix + [rehab_it.REHAB, "launch", self.dep_file, "--domain", str(self.domain), "--bed", self.bed]
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
                                     env=self.env, start_new_session=True)
        self.out = Output(self.proc, os.path.join(self.folder, "launch.log"))
        self.out.wait_for(r"starting the session", timeout_s, "bed %s's session to start" % self.bed)
        self.started_at = time.monotonic()

    def running(self):
        return self.proc is not None and self.proc.poll() is None

    def faulted(self):
        text = self.out.text() if self.out else ""
        return [l for l in text.splitlines() if "session faulted" in l or "PHASE_FAULTED" in l or "E-stop" in l]

    def service_pids(self):
        """{service: pid} from the launcher's 'started NAME (pid N)' lines (the latest of each)."""
        pids = {}
        for m in re.finditer(r"started (\S+) \(pid (\d+)\)", self.out.text() if self.out else ""):
            pids[m.group(1)] = int(m.group(2))
        return pids

    def stop(self):
        """SIGINT to the launcher (it stops the services in order and names the recording)."""
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self.out.close()
        self.recording = rehab_it.recording_path(self.out.text())
        return self.recording


class Console:
    """A console process of a bed; `url` is its base URL once it printed its ready line."""

    # docs: "console: listening on http://127.0.0.1:PORT/ (bed B, role R)"; what follows the role
    # inside the parentheses (", Foxglove at /foxglove") is not part of it.
    READY = re.compile(r"console: listening on (https?)://([^/\s]+):(\d+)/ \(bed ([^,\s]+), role ([a-z]+)[,)]")

    def __init__(self, bed, role="therapist", users=None, extra=(), prefix=(), bind=None, env=None, name="console"):
        require_console()
        self.bed = bed
        self.users = users
        argv = list(prefix) + [CONSOLE, "--bed", bed.bed, "--domain", str(bed.domain), "--security", bed.store,
                               "--role", role, "--users", users, "--port", "0"]
        if bind:
            argv += ["--bind", bind]
        argv += list(extra)
        self.argv = argv
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
                                     env=env)
        self.pid = self.proc.pid
        self.out = Output(self.proc, os.path.join(bed.folder, name + ".log"))

    def wait_ready(self, timeout_s=60):
        m = self.out.wait_for(self.READY.pattern, timeout_s, "the console's ready line")
        self.scheme, self.host, self.port = m.group(1), m.group(2), int(m.group(3))
        self.url = "%s://%s:%d/" % (self.scheme, self.host, self.port)
        self.ready_line = m.group(0)
        return self

    def stop(self):
        rc = stop_process(self.proc, signal.SIGTERM, 30)
        self.out.close()
        return rc

    def rss_kb(self):
        return proc_rss_kb(self.pid)

    def cpu_ticks(self):
        return proc_cpu_ticks(self.pid)


def add_user(users_file, name, role, password, beds=None):
    require_console()
    argv = [CONSOLE, "--add-user", users_file, name, "--role", role]
    if beds:
        argv += ["--beds", ",".join(beds)]
    r = subprocess.run(argv, input=password + "\n", stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                       timeout=60)
    if r.returncode != 0:
        fail("console --add-user %s failed (%d): %s" % (name, r.returncode, r.stdout))
    return users_file


def http_request(host, port, method, path, body=None, headers=None, timeout=10):
    """(status, headers dict (lower-case names), body text)."""
    c = http.client.HTTPConnection(host, port, timeout=timeout)
    try:
        data = json.dumps(body) if isinstance(body, (dict, list)) else body
        h = dict(headers or {})
        if data is not None:
            h.setdefault("Content-Type", "application/json")
        c.request(method, path, body=data, headers=h)
        r = c.getresponse()
        return r.status, {k.lower(): v for k, v in r.getheaders()}, r.read().decode(errors="replace")
    finally:
        c.close()


def login(host, port, user, password):
    status, _, body = http_request(host, port, "POST", "/api/login", {"user": user, "password": password})
    if status != 200:
        fail("POST /api/login as %s: HTTP %d %s (expected 200 with a token)" % (user, status, body[:300]))
    try:
        token = json.loads(body)["token"]
    except (ValueError, KeyError):
        fail("POST /api/login as %s: 200 without a token: %s" % (user, body[:300]))
    return token


# --- /proc ----------------------------------------------------------------------------------------

def proc_rss_kb(pid):
    try:
        with open("/proc/%d/status" % pid) as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except FileNotFoundError:
        return None
    return None


def proc_cpu_ticks(pid):
    """utime + stime of one process (clock ticks); None when it is gone."""
    try:
        with open("/proc/%d/stat" % pid) as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError):
        return None
    return int(fields[11]) + int(fields[12])


def cpu_of(pids):
    """{pid: ticks} of the processes that are alive."""
    out = {}
    for p in pids:
        t = proc_cpu_ticks(p)
        if t is not None:
            out[p] = t
    return out


def cores_used(before, after, seconds):
    """Cores used between two cpu_of() snapshots, over the processes alive at both."""
    hz = os.sysconf("SC_CLK_TCK")
    return sum(after[p] - before[p] for p in after if p in before) / hz / seconds


# --- a minimal WebSocket client -----------------------------------------------------------------

class WsClosed(Exception):
    def __init__(self, code, reason):
        super().__init__("closed by the server: %s %s" % (code, reason))
        self.code = code
        self.reason = reason


class WsClient:
    """RFC 6455 client over a plain socket. `rcvbuf` sets SO_RCVBUF before connecting (a small one
    makes a client that stops reading fill its TCP window at once)."""

    def __init__(self, host, port, path, subprotocol, rcvbuf=None, timeout=10):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        if rcvbuf:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        self.sock.settimeout(timeout)
        self.sock.connect((host, port))
        key = base64.b64encode(os.urandom(16)).decode()
        req = ("GET %s HTTP/1.1\r\nHost: %s:%d\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
               "Sec-WebSocket-Key: %s\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: %s\r\n\r\n" %
               (path, host, port, key, subprotocol))
        self.sock.sendall(req.encode())
        self.buf = b""
        while b"\r\n\r\n" not in self.buf:
            chunk = self.sock.recv(4096)
            if not chunk:
                raise Failure("the server closed the connection during the WebSocket handshake of %s" % path)
            self.buf += chunk
        head, self.buf = self.buf.split(b"\r\n\r\n", 1)
        lines = head.decode(errors="replace").split("\r\n")
        self.status = int(lines[0].split()[1])
        self.headers = {l.split(":", 1)[0].strip().lower(): l.split(":", 1)[1].strip() for l in lines[1:] if ":" in l}
        self.bytes_read = 0
        self.closed = None

    def _read_exact(self, n):
        while len(self.buf) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise WsClosed(None, "connection closed without a close frame")
            self.bytes_read += len(chunk)
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def recv(self):
        """The next message: (opcode, payload bytes); answers pings; WsClosed on a close frame."""
        message = b""
        first_opcode = None
        while True:
            b0, b1 = self._read_exact(2)
            fin, opcode = b0 & 0x80, b0 & 0x0F
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack(">H", self._read_exact(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", self._read_exact(8))[0]
            if b1 & 0x80:
                mask = self._read_exact(4)
                data = bytes(c ^ mask[i % 4] for i, c in enumerate(self._read_exact(n)))
            else:
                data = self._read_exact(n)
            if opcode == 0x8:
                code = struct.unpack(">H", data[:2])[0] if len(data) >= 2 else None
                self.closed = (code, data[2:].decode(errors="replace"))
                try:
                    self._send(0x8, data[:2])
                except OSError:
                    pass
                raise WsClosed(*self.closed)
            if opcode == 0x9:
                self._send(0xA, data)
                continue
            if opcode == 0xA:
                continue
            if opcode != 0x0:
                first_opcode = opcode
            message += data
            if fin:
                return first_opcode, message

    def _send(self, opcode, payload):
        mask = os.urandom(4)
        n = len(payload)
        head = bytes([0x80 | opcode])
        if n < 126:
            head += bytes([0x80 | n])
        elif n < 65536:
            head += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            head += bytes([0x80 | 127]) + struct.pack(">Q", n)
        self.sock.sendall(head + mask + bytes(c ^ mask[i % 4] for i, c in enumerate(payload)))

    def send_text(self, obj):
        self._send(0x1, (json.dumps(obj) if not isinstance(obj, str) else obj).encode())

    def send_binary(self, data):
        self._send(0x2, data)

    def close(self):
        try:
            self._send(0x8, struct.pack(">H", 1000))
        except OSError:
            pass
        try:
            self.sock.close()
        except OSError:
            pass


def ws_connect(host, port, path, subprotocol, token=None, rcvbuf=None, timeout=10):
    """A WebSocket on `path` (?token= when given); Failure unless the server switched protocols."""
    full = path + ("?token=%s" % token if token else "")
    c = WsClient(host, port, full, subprotocol, rcvbuf=rcvbuf, timeout=timeout)
    if c.status != 101:
        raise Failure("GET %s: HTTP %d, expected 101 Switching Protocols" % (path, c.status))
    if c.headers.get("sec-websocket-protocol") != subprotocol:
        raise Failure("GET %s: the server chose subprotocol %r, expected %r" %
                      (path, c.headers.get("sec-websocket-protocol"), subprotocol))
    return c


def percentile(values, p):
    if not values:
        return float("nan")
    s = sorted(values)
    k = (len(s) - 1) * p / 100.0
    lo = int(k)
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (s[hi] - s[lo]) * (k - lo)
