#!/usr/bin/env python3
"""A thin caller of `rata bench swarm`: the sweep from 15 to 2000 robots over iceoryx2 and
channels (event wait), repeated, with a host-speed check before and after (this VM's host
load changes), printed as a markdown table of medians (docs/design/swarm.md).

Usage: scripts/bench-swarm.py [--repeat N] [--sizes 15,100,...] [--rata PATH] [--out DIR]

Everything is measured by `rata bench swarm` (see docs/guide.md); this only runs
it, times a fixed computation around it, and formats the medians. Builds nothing: run
`cargo build --release` first."""
import argparse
import json
import statistics
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def host_speed(rata):
    # The exact optimum of the paper's 100 instances, best of 3.
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        subprocess.run([rata, "suite", "--file", str(ROOT / "scenarios/iros2021-numerical.json"),
                        "--methods", "exact", "--json"], capture_output=True, check=True)
        best = min(best, time.perf_counter() - t)
    return best


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--sizes", default="15,100,200,500,1000,2000")
    p.add_argument("--rata", default=str(ROOT / "target/release/rata"))
    p.add_argument("--out")
    a = p.parse_args()
    before = host_speed(a.rata)
    cmd = [a.rata, "bench", "swarm", "--robots", a.sizes, "--transport", "iceoryx2,channels",
           "--wait", "event", "--repeat", str(a.repeat), "--json"] + (["--out", a.out] if a.out else [])
    doc = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout)
    after = host_speed(a.rata)
    m = doc["machine"]
    print(f"Medians of {a.repeat} runs (`scripts/bench-swarm.py --repeat {a.repeat}`), commit {m['commit']}, "
          f"load {m['load_before']} before; host check {before:.2f} s before, {after:.2f} s after.\n")
    print("| robots | transport | start-up s | auction s | rounds | bidders/round | round mean us | "
          "peak shm MB | auctioneer RSS MB | robot RSS MB |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    groups = {}
    for r in doc["results"]:
        groups.setdefault((r["robots"], r["transport"]), []).append(r)
    for (n, t), rs in groups.items():
        md = lambda k: statistics.median(r[k] for r in rs)
        robot = f"{md('robot_peak_rss_mb'):.1f}" if t == "iceoryx2" else "(threads)"
        print(f"| {n} | {t} | {md('startup_s'):.2f} | {md('auction_s'):.3f} | {md('rounds'):.0f} | "
              f"{md('mean_bidders'):.1f} | {md('round_us'):.0f} | {md('peak_shm_mb'):.1f} | "
              f"{md('peak_rss_mb'):.0f} | {robot} |")


if __name__ == "__main__":
    main()
