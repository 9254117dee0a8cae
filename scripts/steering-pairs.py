#!/usr/bin/env python3
"""What steering the restarts costs over a real transport: interleaved runs of one search
(`--stages all`), the default (restarts steered by the certificate) and `--unsteered`, and
per round of the three the ratio of each auction time to one search's (so a load that
comes and goes hits the three alike).

Usage: scripts/steering-pairs.py [--scenario FILE] [--runs N] [--transport T]
Prints one line per mode (rounds, restarts, median auction ms) and the median and worst
of the per-round ratios to one search."""
import argparse
import json
import os
import statistics
import subprocess

MODES = {"one search": ["--stages", "all"], "steered": [], "unsteered": ["--unsteered"]}


def run(rata, scenario, transport, extra):
    args = [rata, "run", "--no-optimum", "--json", "--transport", transport] + extra
    if scenario:
        args += ["--scenario", scenario]
    out = subprocess.run(args, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--scenario")
    p.add_argument("--runs", type=int, default=20)
    p.add_argument("--transport", default="iceoryx2")
    a = p.parse_args()
    here = os.path.dirname(os.path.abspath(__file__))
    rata = os.path.join(here, "..", "target", "release", "rata")
    seen = {m: [] for m in MODES}
    for _ in range(a.runs):
        for mode, extra in MODES.items():
            seen[mode].append(run(rata, a.scenario, a.transport, extra))
    one = [r["timings"]["auction_s"] for r in seen["one search"]]
    for mode, reports in seen.items():
        times = [r["timings"]["auction_s"] for r in reports]
        ratios = [t / o for t, o in zip(times, one)]
        r = reports[0]
        print(
            f"{mode:10}  {r['rounds']} rounds, {r['restarts']} restarts, min ln P "
            f"{r['min_log_success']:.6f}; auction median {statistics.median(times) * 1e3:.2f} ms; "
            f"to one search: median {statistics.median(ratios):.2f}, worst {max(ratios):.2f}"
        )


if __name__ == "__main__":
    main()
