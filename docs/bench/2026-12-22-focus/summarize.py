#!/usr/bin/env python3
"""Per scenario and robots: focused exchange rounds (`auction`) against rounds that ask
everyone (`off`), from the CSV of `cargo run --release -p rata-core --example focus_sweep`.
Usage: summarize.py sweep.csv"""
import csv
import math
import sys
from collections import defaultdict

runs = defaultdict(dict)
for row in csv.DictReader(open(sys.argv[1])):
    runs[(row["scenario"], int(row["robots"]), int(row["seed"]))][row["focus"]] = row

print("| scenario | robots | seeds | exchange rounds, off | focused | robots asked, off | focused "
      "| asked, off / focused | seconds (central), off | focused | min success, focused - off: mean "
      "| worst | min ln P better / worse |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
groups = defaultdict(list)
for (scenario, robots, seed), by in sorted(runs.items()):
    groups[(scenario, robots)].append(by)
for (scenario, robots), rows in groups.items():
    n = len(rows)
    mean = lambda f, k: sum(float(r[k][f]) for r in rows) / n
    diff = [math.exp(float(r["auction"]["min_log_success"])) - math.exp(float(r["off"]["min_log_success"]))
            for r in rows]
    logs = [float(r["auction"]["min_log_success"]) - float(r["off"]["min_log_success"]) for r in rows]
    better = sum(1 for d in logs if d > 0)
    worse = sum(1 for d in logs if d < 0)
    asked = mean("asked", "off") / mean("asked", "auction")
    print(f"| {scenario} | {robots} | {n} | {mean('exchange_rounds', 'off'):.1f} | "
          f"{mean('exchange_rounds', 'auction'):.1f} | {mean('asked', 'off'):.0f} | "
          f"{mean('asked', 'auction'):.0f} | {asked:.1f}x | {mean('seconds', 'off'):.2f} | "
          f"{mean('seconds', 'auction'):.2f} | {sum(diff) / n:+.1e} | {min(diff):+.1e} | "
          f"{better} / {worse} |")
