#!/usr/bin/env python3
"""The reference beyond a live swarm's size: per generated family and robot count, the
auction's centralized twin (`greedy-restarts`) and the certified species-price bound it is
checked against, one `rata solve` at a time: the twin's time and min success, the bound's
time, what it proved, and the certified ratio; the peak memory of the whole solve.

Prints a markdown table and writes results.csv (and each solve's JSON) to --out.

Usage: scripts/reference-at-scale.py [--families swarm,contested,wide,generalist,uneven]
           [--robots 2000,10000] [--count 3] [--reference-seconds 60]
           [--rata target/release/rata] --out DIR
"""
import argparse
import csv
import json
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def solve(rata, scenario, seconds, out):
    """`rata solve --method greedy-restarts --json` under /usr/bin/time: (report, peak MB)."""
    cmd = ["/usr/bin/time", "-f", "peak_kb=%M", rata, "solve", "--scenario", str(scenario),
           "--method", "greedy-restarts", "--reference-seconds", str(seconds), "--json"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"{scenario}: rata solve exited {p.returncode}: {p.stderr.strip()}")
    out.write_text(p.stdout)
    peak = re.search(r"peak_kb=(\d+)", p.stderr)
    return json.loads(p.stdout), int(peak.group(1)) / 1024 if peak else float("nan")


def instances(rata, family, robots, count, work):
    """The family's suite at that size, one scenario file per instance."""
    suite = work / f"{family}-{robots}.json"
    subprocess.run([rata, "generate", "--family", family, "--count", str(count), "--robots",
                    str(robots), "--out", str(suite)], check=True)
    for inst in json.loads(suite.read_text())["instances"]:
        path = work / f"{inst['name']}-{robots}.json"
        path.write_text(json.dumps(inst))
        yield inst["name"], path


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", default="swarm,contested,wide,generalist,uneven")
    ap.add_argument("--robots", default="2000,10000")
    ap.add_argument("--count", type=int, default=3)
    ap.add_argument("--reference-seconds", type=float, default=60)
    ap.add_argument("--rata", default=str(REPO / "target/release/rata"))
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    print("| family | robots | instance | twin s | twin min success | bound s | bound | ratio | peak MB |")
    print("|---|---|---|---|---|---|---|---|---|")
    for family in a.families.split(","):
        for robots in map(int, a.robots.split(",")):
            for name, path in instances(a.rata, family, robots, a.count, out):
                r, peak = solve(a.rata, path, a.reference_seconds, out / f"{name}-{robots}.out.json")
                bound = r.get("bound") or {}
                row = {
                    "family": family, "robots": robots, "instance": name,
                    "twin_s": r["seconds"], "twin_min_success": r["min_success"],
                    "reference": r["reference"]["reached"],
                    "reference_s": r["reference"]["seconds"],
                    "bound_min_success": bound.get("min_success", r["min_success"]),
                    "ratio": r.get("ratio_to_bound", r.get("ratio_to_optimum", float("nan"))),
                    "peak_mb": peak,
                }
                rows.append(row)
                print(f"| {family} | {robots} | {name} | {row['twin_s']:.3f} | "
                      f"{row['twin_min_success']:.4f} | {row['reference_s']:.1f} | "
                      f"{row['bound_min_success']:.4f} ({row['reference']}) | "
                      f"{row['ratio']:.4f} | {peak:.0f} |", flush=True)
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    main()
