#!/usr/bin/env python3
"""Per-instance solve times on the paper's 100 instances, from `rata suite --json`:
median, 90th percentile and maximum per method. Usage: scripts/exact-times.py [methods]"""
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
methods = sys.argv[1] if len(sys.argv) > 1 else "exact,greedy,relaxed,risk-neutral,risk-averse,random"
out = subprocess.run(
    [str(ROOT / "target/release/rata"), "suite", "--file", str(ROOT / "scenarios/iros2021-numerical.json"), "--methods", methods, "--json"],
    capture_output=True, text=True, check=True,
)
doc = json.loads(out.stdout)
print("| method | median ms | p90 ms | max ms |")
print("|---|---|---|---|")
for m in methods.split(","):
    t = sorted(i["methods"][m]["seconds"] * 1e3 for i in doc["instances"])
    print(f"| {m} | {statistics.median(t):.3f} | {t[int(0.9 * (len(t) - 1))]:.3f} | {t[-1]:.3f} |")
