#!/usr/bin/python3
"""Print, for every failed test of a ctest JUnit file (ctest --output-junit), the lines of its
output that say what failed and its last lines: the end of a long log shows why tests failed."""
import argparse
import re
import sys
import xml.etree.ElementTree as ET

FAILURE = re.compile(r"\b(FAIL|FAILED|fail|failed|error|Error|ERROR|Timeout|timed out|not met|assert)", re.ASCII)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("junit", help="the JUnit XML file ctest --output-junit wrote")
    ap.add_argument("--lines", type=int, default=15, help="failure lines and last lines per test (default 15)")
    a = ap.parse_args()
    try:
        root = ET.parse(a.junit).getroot()
    except (OSError, ET.ParseError) as e:
        sys.exit(f"failure_summary: {a.junit}: {e}")
    failed = [t for t in root.iter("testcase") if t.get("status") not in ("run", "passed", None) or t.find("failure") is not None]
    if not failed:
        return
    print(f"\n==== {len(failed)} failed test(s): why ====")
    for t in failed:
        out = t.findtext("system-out") or ""
        lines = [l for l in out.splitlines() if l.strip()]
        print(f"\n--- {t.get('name')} ({t.get('status')}, {t.get('time')} s) ---")
        marked = [l for l in lines if FAILURE.search(l)][: a.lines]
        for l in marked:
            print("  ! " + l[:400])
        if marked:
            print("  ...")
        for l in lines[-a.lines:]:
            print("    " + l[:400])


if __name__ == "__main__":
    main()
