#!/usr/bin/env python3
"""Exact's estimates against its runs: `rata solve --estimate --json`, then `rata solve
--method exact --no-reference --json` under /usr/bin/time, per scenario file. Prints a
markdown table: estimated and measured seconds (the whole process), their ratio, estimated
and peak memory.

Usage: scripts/estimates.py [--rata target/release/rata] SCENARIO...
"""
import argparse
import json
import subprocess
import time
from pathlib import Path


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rata", default="target/release/rata")
    ap.add_argument("scenarios", nargs="+")
    a = ap.parse_args()
    print("| instance | estimated s | measured s | measured / estimated | estimated MB | peak MB |")
    print("|---|---|---|---|---|---|")
    for f in a.scenarios:
        est = json.loads(subprocess.run([a.rata, "solve", "--scenario", f, "--estimate", "--json"],
                                        capture_output=True, text=True, check=True).stdout)
        start = time.monotonic()
        out = subprocess.run(["/usr/bin/time", "-f", "%M", a.rata, "solve", "--scenario", f,
                              "--method", "exact", "--no-reference", "--json",
                              "--max-seconds", "3600"], capture_output=True, text=True, check=True)
        seconds = time.monotonic() - start
        peak_mb = int(out.stderr.strip().splitlines()[-1]) / 1024
        print(f"| {Path(f).name} | {est['seconds']:.2f} | {seconds:.2f} | "
              f"{seconds / est['seconds']:.2f} | {est['bytes'] / 1e6:.0f} | {peak_mb:.0f} |",
              flush=True)


if __name__ == "__main__":
    main()
