#!/usr/bin/env python3
"""A Cyclone DDS subscriber reads every EMG frame a Fast DDS writer of the system publishes.
Both on this host only: the writer in the development mode (--insecure: UDP on 127.0.0.1, unicast
discovery to this host's participant ids), Cyclone configured the same way (no multicast, its
peer 127.0.0.1). Their types come from the same IDL, each vendor's own code generator.
usage: cyclone_test.py PUBLISHER SUBSCRIBER"""
import os
import subprocess
import sys
import tempfile

PUB, SUB = sys.argv[1], sys.argv[2]
COUNT = 1001
domain = 150 + os.getpid() % 50
bed = "interop%d" % os.getpid()

config = """<CycloneDDS><Domain id="any">
  <General><Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>
           <AllowMulticast>false</AllowMulticast></General>
  <Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>60</MaxAutoParticipantIndex>
             <Peers><Peer address="127.0.0.1"/></Peers></Discovery>
</Domain></CycloneDDS>"""
folder = tempfile.mkdtemp(prefix="rehab-interop-")
cfg = os.path.join(folder, "cyclone.xml")
with open(cfg, "w") as f:
    f.write(config)
env = dict(os.environ, CYCLONEDDS_URI="file://" + cfg)
sub = subprocess.Popen([SUB, str(domain), bed, str(COUNT), "60"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       text=True, env=env)
pub = subprocess.run([PUB, "--domain", str(domain), "--bed", bed, "--count", str(COUNT)], stdout=subprocess.PIPE,
                     stderr=subprocess.STDOUT, text=True, timeout=90)
try:
    out, _ = sub.communicate(timeout=70)
except subprocess.TimeoutExpired:
    sub.kill()
    out, _ = sub.communicate()
print(pub.stdout.strip())
print(out.strip())
if pub.returncode != 0:
    print("FAIL: the Fast DDS publisher exited with %d" % pub.returncode)
    sys.exit(1)
if sub.returncode != 0:
    print("FAIL: the Cyclone DDS subscriber did not receive every frame right (exit %d)" % sub.returncode)
    sys.exit(1)
print("PASS: Cyclone DDS read %d of %d EMG frames of a Fast DDS writer, content checked" % (COUNT, COUNT))
