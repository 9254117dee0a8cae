#!/usr/bin/env python3
"""What `rata run --trace` costs: the same swarm run alternately with and without a trace
(`--no-optimum`, a fresh run id each time), the auction's own time (`timings.auction_s`) and
its rounds compared. Prints per mode the median auction time, the median per-round time, and
the traced/untraced ratio of the medians; with --out, one CSV row per run.

Usage: scripts/trace-cost.py [--rata target/release/rata] [--scenario FILE] [--transport T] [--runs 15]
       [--out runs.csv]
"""
import argparse
import csv
import json
import random
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path


def one(rata, scenario, transport, trace):
    cmd = [rata, "run", "--no-optimum", "--json", "--transport", transport]
    if scenario:
        cmd += ["--scenario", scenario]
    if trace:
        cmd += ["--trace", trace]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"{' '.join(cmd)}: {out.stderr.strip()}")
    r = json.loads(out.stdout)
    return {
        "traced": bool(trace),
        "auction_s": r["timings"]["auction_s"],
        "rounds": r["rounds"],
        "round_mean_us": r["round_cost"]["mean_us"],
        "latency_p50_us": r["latency_us"]["p50"],
        "assignment": json.dumps(r["assignment"]),
        "trace_bytes": (r["trace"] or {}).get("bytes", 0),
    }


def ratio_interval(rows, resamples=2000):
    """95% bootstrap interval of median(traced auction) / median(untraced auction): runs of
    the default swarm vary by about 20% each, so the ratio of two medians is itself noisy."""
    rng = random.Random(0)
    on = [r["auction_s"] for r in rows if r["traced"]]
    off = [r["auction_s"] for r in rows if not r["traced"]]
    ratios = sorted(
        statistics.median(rng.choices(on, k=len(on))) / statistics.median(rng.choices(off, k=len(off)))
        for _ in range(resamples))
    return ratios[int(0.025 * resamples)], ratios[int(0.975 * resamples) - 1]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rata", default="target/release/rata")
    p.add_argument("--scenario")
    p.add_argument("--transport", default="iceoryx2")
    p.add_argument("--runs", type=int, default=15, help="runs per mode, alternating")
    p.add_argument("--out")
    a = p.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        trace = str(Path(tmp) / "run.json")
        for k in range(a.runs):
            # Alternate which goes first, so drift in the host's state weighs on both.
            for traced in ([False, True] if k % 2 == 0 else [True, False]):
                rows.append(one(a.rata, a.scenario, a.transport, trace if traced else None))
    if len({r["assignment"] for r in rows}) != 1:
        sys.exit("the allocation differs between runs: " + str({r["assignment"] for r in rows}))
    med = {}
    for traced in (False, True):
        mine = [r for r in rows if r["traced"] == traced]
        med[traced] = {k: statistics.median(r[k] for r in mine)
                       for k in ("auction_s", "round_mean_us", "latency_p50_us", "rounds", "trace_bytes")}
    for traced, name in ((False, "off"), (True, "on")):
        m = med[traced]
        print(f"tracing {name:3}: auction {m['auction_s'] * 1e3:8.2f} ms (median of {a.runs}), "
              f"round {m['round_mean_us']:7.1f} us, latency p50 {m['latency_p50_us']:6.0f} us, "
              f"{m['rounds']:.0f} rounds, trace {m['trace_bytes'] / 1e6:.2f} MB")
    lo, hi = ratio_interval(rows)
    print(f"on / off: auction {med[True]['auction_s'] / med[False]['auction_s']:.3f} "
          f"(95% bootstrap interval {lo:.3f}-{hi:.3f}), "
          f"round {med[True]['round_mean_us'] / med[False]['round_mean_us']:.3f}; "
          f"same allocation in all {len(rows)} runs")
    if a.out:
        with open(a.out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)


if __name__ == "__main__":
    main()
