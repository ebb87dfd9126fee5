#!/usr/bin/env python3
"""Counts the tests a stage ran and skipped, from ctest's JUnit file or Google Test XML files, and
with CI set fails on any skip not listed for the stage in tests/allowed-skips.txt.
    skips.py STAGE FILE.xml [FILE.xml ...]
Prints: 'test: STAGE: N tests, S skipped (A by design: names)'."""
import os
import sys
import xml.etree.ElementTree as ET

stage, files = sys.argv[1], sys.argv[2:]
allowed = set()
here = os.path.dirname(os.path.abspath(__file__))
for line in open(os.path.join(here, "..", "..", "tests", "allowed-skips.txt")):
    parts = line.split()
    if len(parts) == 2 and not line.startswith("#") and parts[0] == stage:
        allowed.add(parts[1])
total, skipped = 0, []
for f in files:
    for case in ET.parse(f).getroot().iter("testcase"):
        name = case.get("name", "")
        if case.get("classname") and "." not in name:  # gtest XML: classname = suite
            name = case.get("classname") + "." + name
        total += 1
        if case.find("skipped") is not None or case.get("status") in ("notrun", "disabled") or case.get("result") == "skipped":
            skipped.append(name)
by_design = [s for s in skipped if s in allowed]
other = [s for s in skipped if s not in allowed]
print(f"test: {stage}: {total} tests, {len(skipped)} skipped ({len(by_design)} by design"
      + (": " + " ".join(by_design) if by_design else "") + ")")
if other:
    print(f"test: {stage}: skipped, not allowed by tests/allowed-skips.txt: {' '.join(other)}")
    if os.environ.get("CI"):
        print("test: CI=true: a skipped test is a failure here (a part is missing: jackd, data, Chromium?)")
        sys.exit(1)
if total == 0:
    print(f"test: {stage}: no test results in {' '.join(files)}")
    sys.exit(1)
