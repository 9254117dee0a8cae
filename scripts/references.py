#!/usr/bin/env python3
"""The references at swarm scale: for each family and size, `rata generate` instances, and
`rata solve --method greedy-restarts --json` on each, under /usr/bin/time for the peak
memory. Prints a markdown table: what the reference reached (optimum or bound), the
certificate (the best allocation in hand over the bound: the optimum lies between them),
greedy-restarts' ratio to the reference, the reference's seconds and the process's peak
memory.

Usage: scripts/references.py [--families swarm,contested] [--sizes 250,500,1000,2000]
                             [--count 4] [--seed 1] [--reference-seconds 30]
                             [--rata target/release/rata]
"""
import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path


def solve(rata, scenario, budget):
    cmd = ["/usr/bin/time", "-f", "%M", rata, "solve", "--scenario", str(scenario),
           "--method", "greedy-restarts", "--reference-seconds", str(budget), "--json"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    peak_kb = int(out.stderr.strip().splitlines()[-1])
    return json.loads(out.stdout), peak_kb


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--families", default="swarm,contested")
    ap.add_argument("--sizes", default="250,500,1000,2000")
    ap.add_argument("--count", type=int, default=4)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--reference-seconds", type=float, default=30)
    ap.add_argument("--rata", default="target/release/rata")
    a = ap.parse_args()
    print("| family | robots | model | reached | certificate | greedy-restarts / reference "
          "| seconds | peak memory |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for family in a.families.split(","):
            for size in a.sizes.split(","):
                suite = Path(tmp) / f"{family}-{size}.json"
                subprocess.run([a.rata, "generate", "--family", family, "--robots", size,
                                "--count", str(a.count), "--seed", str(a.seed),
                                "--out", str(suite)], check=True)
                for k, inst in enumerate(json.loads(suite.read_text())["instances"]):
                    one = Path(tmp) / f"{family}-{size}-{k}.json"
                    one.write_text(json.dumps(inst))
                    v, peak_kb = solve(a.rata, one, a.reference_seconds)
                    ref = v["reference"]
                    if v.get("optimum"):
                        cert, ratio = 1.0, v["ratio_to_optimum"]
                    elif v.get("bound"):
                        b = v["bound"]
                        cert = b["reached_min_success"] / b["min_success"] if b["min_success"] else 1.0
                        ratio = v["ratio_to_bound"]
                    else:
                        cert, ratio = float("nan"), float("nan")
                    model = inst.get("variance_model", "independent")
                    print(f"| {family} | {size} | {model} | {ref['reached']} | {cert:.5f} "
                          f"| {ratio:.5f} | {ref['seconds']:.2f} | {peak_kb / 1024:.0f} MB |",
                          flush=True)


if __name__ == "__main__":
    sys.exit(main())
