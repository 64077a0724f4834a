"""DDS Security for the multi-process tests. Every deployment is secured by default, so each test
process gets an identity store of its own (a new clinic CA in a temporary folder, named by
REHAB_SECURITY_DIR, which every rehab process reads), and issues up front the identities of the
tools it starts besides the launcher (an observer, a therapist station)."""
import os
import subprocess
import tempfile

_STORE = None


def use_test_store():
    """A new identity store for this test process (REHAB_SECURITY_DIR); returns its folder."""
    global _STORE
    if _STORE is None:
        _STORE = os.path.join(tempfile.mkdtemp(prefix="rehab-security-"), "store")
        os.environ["REHAB_SECURITY_DIR"] = _STORE
    return _STORE


def rehab(bin_dir, *argv):
    out = subprocess.run([os.path.join(bin_dir, "rehab")] + list(argv), stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    if out.returncode != 0:
        raise RuntimeError("rehab %s failed (%d): %s" % (" ".join(argv), out.returncode, out.stdout))
    return out.stdout


def prepare(bin_dir, deployment, bed=None, extra=(), store=None):
    """Issues every identity `deployment` needs (for `bed`), and `extra` identities (e.g.
    "observer.<bed>"), into the test store (created with its CA if needed)."""
    store = store or use_test_store()
    argv = ["security", "deployment", deployment, "--dir", store]
    if bed:
        argv += ["--bed", bed]
    rehab(bin_dir, *argv)
    if extra:
        rehab(bin_dir, "security", "issue", ",".join(extra), "--dir", store)
    return store
