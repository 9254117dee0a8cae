#!/usr/bin/env python3
"""Swarm benchmarks: `rata run` over iceoryx2 and over channels, repeated, summarized as
markdown tables (the README's). Usage: scripts/bench-swarm.py [--repeat N] [--rata PATH]

Measures, per scenario and transport: start-up (spawn to all registered), the auction (first
broadcast to final allocation), rounds, and the round cost split into the slowest robot's bid
computation and the rest (wake-ups, IPC, scheduling). Builds nothing: run
`cargo build --release` first."""
import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run(rata, args):
    out = subprocess.run([rata, "run", "--json", *args], capture_output=True, text=True, timeout=300)
    if out.returncode != 0:
        sys.exit(f"rata run {' '.join(args)} failed: {out.stderr}")
    return json.loads(out.stdout)


def median(xs):
    return statistics.median(xs) if xs else float("nan")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--repeat", type=int, default=10)
    p.add_argument("--rata", default=str(ROOT / "target/release/rata"))
    a = p.parse_args()
    for robots in (25, 50, 100, 200):
        f = ROOT / f"scenarios/swarm-{robots}x5x3.toml"
        if not f.exists():
            subprocess.run([sys.executable, str(ROOT / "scripts/make-swarm-scenario.py"), str(robots)], cwd=ROOT, check=True)

    cases = [("emergency-response (15 robots)", [])]
    cases += [(f"swarm-{n}x5x3 ({n} robots)", ["--scenario", str(ROOT / f"scenarios/swarm-{n}x5x3.toml"), "--no-optimum"]) for n in (25, 50, 100, 200)]
    print(f"Medians of {a.repeat} runs each (`scripts/bench-swarm.py --repeat {a.repeat}`).\n")
    print("| scenario | transport | start-up ms | auction ms | rounds | bidders/round | round us | of it: bid compute us | of it: communication us | greedy agrees |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, args in cases:
        for transport in ("iceoryx2", "channels"):
            rs = [run(a.rata, [*args, "--transport", transport]) for _ in range(a.repeat)]
            agree = all(r["greedy_agrees"] for r in rs)
            rc = [r["round_cost"] for r in rs]
            print(
                f"| {name} | {transport} "
                f"| {median([r['timings']['startup_s'] * 1e3 for r in rs]):.1f} "
                f"| {median([r['timings']['auction_s'] * 1e3 for r in rs]):.1f} "
                f"| {median([r['rounds'] for r in rs]):.0f} "
                f"| {median([c['mean_bidders'] for c in rc]):.1f} "
                f"| {median([c['mean_us'] for c in rc]):.0f} "
                f"| {median([c['bid_compute_us'] for c in rc]):.0f} "
                f"| {median([c['communication_us'] for c in rc]):.0f} "
                f"| {'yes' if agree else 'NO'} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
