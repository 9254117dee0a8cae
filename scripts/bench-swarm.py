#!/usr/bin/env python3
"""Swarm benchmarks: `rata run --json` from 15 to 2000 robots, over iceoryx2 and over
channels, prior knowledge (and measured at 1000), repeated; medians as a markdown table
(the README's), with the commit, the load average before and a host-speed check before and after.

Usage: scripts/bench-swarm.py [--repeat N] [--sizes 15,100,...] [--rata PATH]

Per run: start-up (spawn to every robot registered), auction (first broadcast to the final
allocation), rounds, the median and mean round (broadcast to last bid), peak /dev/shm (the
growth of its used space while the run lives), peak resident memory of the auctioneer and
of a robot (VmHWM). Builds nothing: run `cargo build --release` first."""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run(rata, args):
    out = subprocess.run([rata, "run", "--json", "--no-optimum", *args], capture_output=True, text=True, timeout=600)
    if out.returncode != 0:
        sys.exit(f"rata run {' '.join(args)} failed ({out.returncode}): {out.stderr[-500:]}")
    return json.loads(out.stdout)


def median(xs):
    return statistics.median(xs) if xs else float("nan")


def host_speed(rata):
    # A fixed computation's time (the exact optimum of the paper's 100 instances, best of 3):
    # this VM's host load changes, and this says how fast it was.
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        subprocess.run([rata, "suite", "--file", str(ROOT / "scenarios/iros2021-numerical.json"),
                        "--methods", "exact", "--json"], capture_output=True, check=True)
        best = min(best, time.perf_counter() - t)
    return best


def robot_rss(transport, mb):
    # Over channels the robots are threads of the auctioneer: no robot process to measure.
    return f"{mb:.1f}" if transport == "iceoryx2" else "(threads)"


def scenario(n):
    if n == 15:
        return []
    f = ROOT / f"scenarios/swarm-{n}x5x3.toml"
    if not f.exists():
        subprocess.run([sys.executable, str(ROOT / "scripts/make-swarm-scenario.py"), str(n)], cwd=ROOT, check=True)
    return ["--scenario", str(f)]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--sizes", default="15,100,200,500,1000,2000")
    p.add_argument("--rata", default=str(ROOT / "target/release/rata"))
    a = p.parse_args()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    load_before, speed_before = os.getloadavg(), host_speed(a.rata)
    cases = [(n, "prior", t) for n in map(int, a.sizes.split(",")) for t in ("iceoryx2", "channels")]
    if 1000 in map(int, a.sizes.split(",")):
        cases += [(1000, "measured", t) for t in ("iceoryx2", "channels")]
    rows = []
    for n, knowledge, transport in cases:
        args = [*scenario(n), "--transport", transport, "--knowledge", knowledge]
        rs = [run(a.rata, args) for _ in range(a.repeat)]
        m = lambda f: median([f(r) for r in rs])
        rows.append(
            f"| {n} | {knowledge} | {transport} "
            f"| {m(lambda r: r['timings']['startup_s']):.2f} "
            f"| {m(lambda r: r['timings']['auction_s']):.3f} "
            f"| {m(lambda r: r['rounds']):.0f} "
            f"| {m(lambda r: r['round_cost']['mean_bidders']):.1f} "
            f"| {m(lambda r: r['round_cost']['p50_us']):.0f} "
            f"| {m(lambda r: r['round_cost']['mean_us']):.0f} "
            f"| {m(lambda r: r['usage']['peak_shm_mb']):.1f} "
            f"| {m(lambda r: r['usage']['auctioneer_peak_rss_mb']):.0f} "
            f"| {robot_rss(transport, m(lambda r: r['usage']['robot_peak_rss_mb']))} "
            f"| {'yes' if all(r['dropped'] == [] for r in rs) else 'NO'} |"
        )
        print(rows[-1], file=sys.stderr, flush=True)
    speed_after = host_speed(a.rata)
    print(f"Medians of {a.repeat} runs (`scripts/bench-swarm.py --repeat {a.repeat}`), commit {commit}, "
          f"load average {load_before[0]:.2f} before; host check (exact on the paper's 100 "
          f"instances, best of 3) {speed_before:.2f} s before and {speed_after:.2f} s after.\n")
    print("| robots | knowledge | transport | start-up s | auction s | rounds | bidders/round | round p50 us | round mean us | peak shm MB | auctioneer RSS MB | robot RSS MB | none dropped |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
