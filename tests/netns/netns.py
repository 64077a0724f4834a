"""Network namespaces for the multi-host tests: one namespace per host (board, pc, monitor, …)
joined by veth pairs to a Linux bridge in a switch namespace of its own, so no interface, address
or route of the machine itself is touched and traffic flows only between these namespaces.
Names are unique per run (process id); everything is removed on exit, also after an exception
or SIGTERM (ctest's timeout)."""
import atexit
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "integration"))
sys.path.insert(0, os.path.join(HERE, "..", "fault"))


class NetnsError(Exception):
    pass


def require_root(test):
    if os.geteuid() != 0:
        print("FAIL: %s needs root (it creates network namespaces, veth pairs and a bridge with `ip`); "
              "run it as root (CI does)" % test)
        sys.exit(1)
    if shutil.which("ip") is None:
        print("FAIL: %s needs iproute2 (`ip`); apt-get install iproute2" % test)
        sys.exit(1)


def sh(*argv, check=True):
    r = subprocess.run(list(argv), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=30)
    if check and r.returncode != 0:
        raise NetnsError("%s: %s" % (" ".join(argv), r.stderr.strip()))
    return r


class Network:
    """Hosts on one bridged /24. `net.run(host, argv)` starts a process inside a host's namespace."""

    def __init__(self, hosts):
        self.tag = "rh%d" % (os.getpid() % 100000)
        self.subnet = 10 + os.getpid() % 200
        self.switch = self.tag + "-sw"
        self.hosts = {}
        self.procs = []
        self._removed = False
        atexit.register(self.remove)
        self._old_term = signal.signal(signal.SIGTERM, self._on_term)
        try:
            self._create(hosts)
        except Exception:
            self.remove()
            raise

    def _on_term(self, signum, frame):
        self.remove()
        sys.exit(1)

    def _create(self, hosts):
        sh("ip", "netns", "add", self.switch)
        sh("ip", "netns", "exec", self.switch, "ip", "link", "set", "lo", "up")
        sh("ip", "netns", "exec", self.switch, "ip", "link", "add", "br0", "type", "bridge")
        sh("ip", "netns", "exec", self.switch, "ip", "link", "set", "br0", "up")
        for i, name in enumerate(hosts, start=1):
            ns = "%s-%s" % (self.tag, name)
            inner, outer = "%s%dh" % (self.tag, i), "%s%ds" % (self.tag, i)
            address = "10.%d.0.%d" % (self.subnet, i)
            sh("ip", "netns", "add", ns)
            self.hosts[name] = {"ns": ns, "address": address, "switch_port": outer}
            sh("ip", "link", "add", inner, "type", "veth", "peer", "name", outer)
            sh("ip", "link", "set", inner, "netns", ns)
            sh("ip", "link", "set", outer, "netns", self.switch)
            ex = ["ip", "netns", "exec", ns]
            sh(*ex, "ip", "link", "set", inner, "name", "eth0")
            sh(*ex, "ip", "link", "set", "lo", "up")
            sh(*ex, "ip", "addr", "add", address + "/24", "dev", "eth0")
            sh(*ex, "ip", "link", "set", "eth0", "up")
            # DDS discovery is multicast (239.255.0.1): route it out of eth0.
            sh(*ex, "ip", "route", "add", "224.0.0.0/4", "dev", "eth0")
            sh("ip", "netns", "exec", self.switch, "ip", "link", "set", outer, "master", "br0")
            sh("ip", "netns", "exec", self.switch, "ip", "link", "set", outer, "up")
        # The first host reaches every other (a UDP datagram answered) before anything starts.
        names = list(self.hosts)
        for b in names[1:]:
            self._check_reach(names[0], b)

    def _check_reach(self, a, b):
        port = 40000 + os.getpid() % 20000
        echo = ("import socket,sys\ns=socket.socket(socket.AF_INET,socket.SOCK_DGRAM)\ns.bind(('%s',%d))\n"
                "s.settimeout(10)\nd,addr=s.recvfrom(64)\ns.sendto(d,addr)\n" % (self.hosts[b]["address"], port))
        ask = ("import socket,sys,time\ns=socket.socket(socket.AF_INET,socket.SOCK_DGRAM)\ns.settimeout(0.2)\n"
               "for i in range(40):\n  s.sendto(b'rehab',('%s',%d))\n  try:\n    s.recvfrom(64); sys.exit(0)\n"
               "  except socket.timeout: pass\nsys.exit(1)\n" % (self.hosts[b]["address"], port))
        server = subprocess.Popen(["ip", "netns", "exec", self.hosts[b]["ns"], sys.executable, "-c", echo])
        try:
            time.sleep(0.1)
            ok = sh("ip", "netns", "exec", self.hosts[a]["ns"], sys.executable, "-c", ask, check=False).returncode == 0
        finally:
            server.kill()
            server.wait()
        if not ok:
            raise NetnsError("host %s cannot reach %s (%s)" % (a, b, self.hosts[b]["address"]))

    def udp_drops(self):
        """Per host: UDP datagrams dropped for a full receive or send buffer, and input errors."""
        out = {}
        for name, h in self.hosts.items():
            lines = [l.split() for l in sh("ip", "netns", "exec", h["ns"], "cat", "/proc/net/snmp").stdout.splitlines()
                     if l.startswith("Udp:")]
            if len(lines) >= 2:
                row = dict(zip(lines[0][1:], (int(v) for v in lines[1][1:])))
                out[name] = {k: row.get(k, 0) for k in ("InErrors", "RcvbufErrors", "SndbufErrors")}
        return out

    def address(self, host):
        return self.hosts[host]["address"]

    def run(self, host, argv, **kw):
        p = subprocess.Popen(["ip", "netns", "exec", self.hosts[host]["ns"]] + list(argv), **kw)
        self.procs.append(p)
        return p

    def cut(self, host, how):
        """Cuts `host` off the network: its switch port down; or the link left up and every frame
        dropped — by the bridge (port state disabled, `block`) or by 100 % loss both ways (`netem`,
        where the kernel has sch_netem)."""
        port = self.hosts[host]["switch_port"]
        if how == "down":
            sh("ip", "netns", "exec", self.switch, "ip", "link", "set", port, "down")
        elif how == "block":
            sh("ip", "netns", "exec", self.switch, "bridge", "link", "set", "dev", port, "state", "0")
        elif how == "netem":
            sh("ip", "netns", "exec", self.switch, "tc", "qdisc", "add", "dev", port, "root", "netem", "loss", "100%")
            sh("ip", "netns", "exec", self.hosts[host]["ns"], "tc", "qdisc", "add", "dev", "eth0", "root", "netem",
               "loss", "100%")
        else:
            raise ValueError(how)

    def remove(self):
        if self._removed:
            return
        self._removed = True
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
        deadline = time.monotonic() + 15
        for p in self.procs:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for h in list(self.hosts.values()) + [{"ns": self.switch}]:
            # Deleting a namespace deletes its interfaces (and so both ends of each veth).
            sh("ip", "netns", "del", h["ns"], check=False)
        left = [l for l in sh("ip", "netns", "list", check=False).stdout.splitlines() if l.startswith(self.tag + "-")]
        if left:
            print("WARNING: namespaces left: %s" % left)
        try:
            signal.signal(signal.SIGTERM, self._old_term)
        except (ValueError, TypeError):
            pass


class Output:
    """A process's stdout+stderr collected by a thread (and written to a log file)."""

    def __init__(self, proc, log_path):
        self.proc = proc
        self.lines = []
        self.lock = threading.Lock()
        self.log = open(log_path, "w")
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        for line in self.proc.stdout:
            self.log.write(line)
            self.log.flush()
            with self.lock:
                self.lines.append(line.rstrip("\n"))

    def text(self):
        with self.lock:
            return "\n".join(self.lines)

    def saw(self, needle):
        with self.lock:
            return any(needle in l for l in self.lines)

    def finish(self, timeout=60):
        """Waits for the process (SIGTERM first if it is still running); returns its exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.thread.join(timeout=5)
        self.log.close()
        return self.proc.returncode


def start(net, host, argv, folder, name, env=None):
    p = net.run(host, argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1, env=env)
    return Output(p, os.path.join(folder, name + ".log"))


def wait_for(cond, timeout_s, what, procs=()):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return
        for o in procs:
            if o.proc.poll() is not None:
                raise NetnsError("%s exited (%s) while waiting for %s" % (o.proc.args[-1], o.proc.returncode, what))
        time.sleep(0.05)
    raise NetnsError("timed out after %.0f s waiting for %s" % (timeout_s, what))


def last_json(output):
    for line in reversed(output.text().splitlines()):
        line = line.strip()
        if line.startswith("{"):
            return json.loads(line)
    raise NetnsError("no JSON result in the output of %s" % " ".join(output.proc.args))


def make_cross_host_deployment(src, folder, script, session_file, wait_limit_s=None, monitor=True,
                               exit_when_finished=True, repetitions=None):
    """deploy/board_pc.json with absolute paths in `folder`, the simulated patient scripted, a
    session of our own and (monitor=True) a third host `monitor` running `rehab monitor --all`."""
    deploy = os.path.join(src, "deploy")
    load = lambda rel: json.load(open(os.path.join(deploy, rel)))
    session = json.load(open(session_file))
    if session["exercise"]["path"]["length_m"] > 0.20:
        # The simulated lower-limb device's envelope ends at 0.25 m: the knee-extension session's
        # path is shortened as in tests/fault (and the rest between repetitions).
        session["exercise"]["path"].update({"length_m": 0.20, "assist_speed_m_s": 0.08, "return_speed_m_s": 0.12})
        session["robot"]["rest_s"] = 0.5
    if wait_limit_s is not None:
        session["aan"]["wait_limit_s"] = wait_limit_s
    if repetitions is not None:
        session["repetitions"] = repetitions
    files = {"session.json": session}
    sim = load("sim/knee_extension_patient.json")
    sim["script"] = script
    files["sim.json"] = sim
    coord = load("coordinator/main.json")
    coord["session"] = os.path.join(folder, "session.json")
    coord["checkpoint_dir"] = folder
    files["coordinator.json"] = coord
    rec = load("recorder/all_topics.json")
    rec["output_dir"] = folder
    rec["metadata_files"] = [coord["session"]]
    files["recorder.json"] = rec
    dep = load("board_pc.json")
    dep["dds_profiles"] = os.path.join(deploy, "dds", "hosts.xml")
    local = {"plant_simulator": "sim.json", "aan_coordinator": "coordinator.json", "session_recorder": "recorder.json"}
    for h in dep["hosts"]:
        for s in h["services"]:
            s["config"] = os.path.join(folder, local[s["name"]]) if s["name"] in local else \
                os.path.join(deploy, s["config"])
    if monitor:
        dep["hosts"].insert(1, {"name": "monitor", "match": ["monitor"], "services": [
            {"name": "monitor", "command": ["${REHAB_BIN}/rehab", "monitor", "--all", "--domain", "${REHAB_DOMAIN}",
                                            "--bed", "${REHAB_BED}", "--dds-profiles", "${REHAB_DDS_PROFILES}",
                                            "--dds-profile", "${REHAB_DDS_PROFILE}"],
             "restart": "never", "max_restarts": 0, "kind": "service", "required": True, "role": "monitor"}]})
    dep["session"]["exit_when_finished"] = exit_when_finished
    files["deployment.json"] = dep
    for name, content in files.items():
        with open(os.path.join(folder, name), "w") as f:
            json.dump(content, f, indent=1)
    return os.path.join(folder, "deployment.json")


def make_clinic_deployment(src, folder, script, session_file, beds, base="clinic.json",
                           profiles="clinic.xml", keep=("station",)):
    """deploy/`base` (clinic.json) with absolute paths in `folder`, its hosts named in `keep` (the
    station) and one host per bed in `beds` (copies of its bed1), every bed running `session_file`
    with the simulated patient scripted and recording into a folder of its own."""
    deploy = os.path.join(src, "deploy")
    load = lambda rel: json.load(open(os.path.join(deploy, rel)))
    dep = load(base)
    dep["dds_profiles"] = os.path.join(deploy, "dds", profiles)
    template = [h for h in dep["hosts"] if h["name"] == "bed1"][0]
    hosts = [h for h in dep["hosts"] if h["name"] in keep]
    for h in hosts:  # the station's console (tests/console tests it) is not part of these runs
        h["services"] = [s for s in h["services"] if s["name"] != "console"]
    sim = load("sim/knee_extension_patient.json")
    sim["script"] = script
    json.dump(sim, open(os.path.join(folder, "sim.json"), "w"))
    coord = load("coordinator/main.json")
    coord["session"] = session_file
    coord["checkpoint_dir"] = folder
    json.dump(coord, open(os.path.join(folder, "coordinator.json"), "w"))
    for bed in beds:
        rec = load("recorder/all_topics.json")
        rec["output_dir"] = os.path.join(folder, bed)
        os.makedirs(rec["output_dir"], exist_ok=True)
        rec["metadata_files"] = [session_file]
        json.dump(rec, open(os.path.join(folder, "recorder-%s.json" % bed), "w"))
        local = {"plant_simulator": "sim.json", "aan_coordinator": "coordinator.json",
                 "session_recorder": "recorder-%s.json" % bed}
        h = json.loads(json.dumps(template))
        h.update({"name": bed, "match": [bed], "bed": bed})
        for sv in h["services"]:
            sv["config"] = os.path.join(folder, local[sv["name"]]) if sv["name"] in local else \
                os.path.join(deploy, sv["config"])
        hosts.append(h)
    dep["hosts"] = hosts
    dep["session"]["exit_when_finished"] = True
    path = os.path.join(folder, "clinic.json")
    json.dump(dep, open(path, "w"), indent=1)
    return path


def host_env(net, host, base=None):
    """The environment of a process on `host`: the addresses deploy/dds/hosts.xml (and the discovery
    server's client profiles) need — this host's own, the board's, the pc's and a third peer's (the
    monitor, else this host)."""
    env = dict(base if base is not None else os.environ)
    own = net.address(host)
    env.update({"REHAB_HOST_ADDRESS": own,
                "REHAB_STATION_ADDRESS": net.address("station") if "station" in net.hosts else own,
                "REHAB_BOARD_ADDRESS": net.address("board") if "board" in net.hosts else own,
                "REHAB_PC_ADDRESS": net.address("pc") if "pc" in net.hosts else own,
                "REHAB_PEER_ADDRESS": net.address("monitor") if "monitor" in net.hosts else own})
    return env


def host_profiles(net, host, folder, template="hosts.xml", extra=None):
    """deploy/dds/<template> with `host`'s addresses (host_env) and `extra` variables filled in, for a
    test's own participant on that host (an observer, a probe); returns the file."""
    src = os.path.join(HERE, "..", "..", "deploy", "dds", template)
    text = open(src).read()
    values = host_env(net, host, {})
    values.update(extra or {})
    for k, v in values.items():
        text = text.replace("${%s}" % k, v)
    out = os.path.join(folder, "%s-%s" % (host, template))
    open(out, "w").write(text)
    return out


def host_bundles(dep, bed, folder, hosts):
    """Per-host DDS Security bundles: every identity of the deployment issued in the test's store,
    then each host given only its own (rehab security bundle); host -> bundle folder."""
    import rehab_security
    bin_dir = os.path.abspath(sys.argv[1])
    rehab_security.prepare(bin_dir, dep, bed)
    out = {}
    for h in hosts:
        out[h] = os.path.join(folder, "bundle-" + h)
        argv = ["security", "bundle", dep, "--host", h, "--out", out[h], "--dir", rehab_security.use_test_store()]
        if bed:
            argv += ["--bed", bed]
        rehab_security.rehab(bin_dir, *argv)
    return out


def new_folder(tag):
    return tempfile.mkdtemp(prefix="rehab-netns-%s-" % tag)
