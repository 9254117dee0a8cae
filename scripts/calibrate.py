#!/usr/bin/env python3
"""Every solver's estimate against its run: for each instance and method, `rata solve
--estimate --json` beside `rata solve --method M --no-reference --json` (the solver's own
`seconds`) under /usr/bin/time (peak RSS). Writes one CSV row per run, then prints per
method the range of measured / estimated time and of peak / estimated memory.

Instances: scenario files, every instance of suite files (`{"instances": [...]}`), and
`--family NAME:ROBOTS:COUNT` (generated with `rata generate`). Methods whose estimate is
beyond `--max-seconds` are skipped (and said so).

`--reestimate CSV` runs no solver: it rewrites the recorded CSV's estimate columns with this
build's estimates (the same instances and families given again), so a change to a cost
model is checked against the measurements already taken.

Usage: scripts/calibrate.py [--rata target/release/rata] [--methods exact,greedy,...]
       [--family contested:500:4 ...] [--out calibration.csv] [--reestimate CSV] FILE...
"""
import argparse
import csv
import json
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

METHODS = "exact,greedy,greedy-restarts,relaxed,risk-neutral,risk-averse,random"


def instances(paths, families, rata, tmp):
    """(name, path of a one-scenario file) for every instance asked for."""
    suites = []
    for f in paths:
        if f.endswith(".json") and "instances" in json.loads(Path(f).read_text()):
            suites.append(f)
        else:
            yield Path(f).stem, f
    for fam in families:
        name, robots, count = fam.split(":")
        out = Path(tmp) / f"{name}-{robots}.json"
        subprocess.run([rata, "generate", "--family", name, "--robots", robots, "--count",
                        count, "--out", str(out)], check=True, capture_output=True)
        suites.append(str(out))
    for s in suites:
        for k, inst in enumerate(json.loads(Path(s).read_text())["instances"]):
            one = Path(tmp) / f"{Path(s).stem}-{k}.json"
            inst = {key: v for key, v in inst.items() if key not in ("paper", "family")}
            one.write_text(json.dumps(inst))
            yield inst.get("name", f"{Path(s).stem}-{k}"), str(one)


def run_one(rata, path, method, max_seconds):
    est = estimate(rata, path, method)
    if est["seconds"] > max_seconds:
        return est, None, None
    out = subprocess.run(
        ["/usr/bin/time", "-f", "%M", rata, "solve", "--scenario", path, "--method", method,
         "--no-reference", "--json", "--max-seconds", str(max_seconds), "--max-memory-gb", "16"],
        capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"{path} {method}: {out.stderr.strip()}")
    peak_kb = int(out.stderr.strip().splitlines()[-1])
    return est, json.loads(out.stdout)["seconds"], peak_kb * 1024


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rata", default="target/release/rata")
    ap.add_argument("--methods", default=METHODS)
    ap.add_argument("--family", action="append", default=[])
    ap.add_argument("--max-seconds", type=float, default=60)
    ap.add_argument("--out", default="calibration.csv")
    ap.add_argument("files", nargs="*")
    ap.add_argument("--reestimate")
    a = ap.parse_args()
    if a.reestimate:
        return reestimate(a)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, path in instances(a.files, a.family, a.rata, tmp):
            robots = robots_of(path)
            for m in a.methods.split(","):
                est, secs, peak = run_one(a.rata, path, m, a.max_seconds)
                if secs is None:
                    print(f"{name} {m}: estimated {est['seconds']:.1f} s, skipped", file=sys.stderr)
                    continue
                rows.append({"instance": name, "robots": robots, "method": m,
                             "estimated_s": est["seconds"], "measured_s": secs,
                             "estimated_bytes": est["bytes"], "peak_rss_bytes": peak})
    write(a.out, rows)
    summary(rows, a.methods.split(","))


def robots_of(path):
    text = Path(path).read_text()
    doc = json.loads(text) if path.endswith(".json") else tomllib.loads(text)
    return sum(s["count"] for s in doc["species"])


def estimate(rata, path, method):
    return json.loads(subprocess.run(
        [rata, "solve", "--scenario", path, "--method", method, "--estimate", "--json"],
        capture_output=True, text=True, check=True).stdout)


def reestimate(a):
    """The recorded rows, their estimates taken again from this build."""
    with open(a.reestimate, newline="") as f:
        rows = list(csv.DictReader(f))
    with tempfile.TemporaryDirectory() as tmp:
        paths = {(name, robots_of(path)): path
                 for name, path in instances(a.files, a.family, a.rata, tmp)}
        for r in rows:
            path = paths.get((r["instance"], int(r["robots"])))
            if path is None:
                sys.exit(f"{r['instance']} ({r['robots']} robots): not among the instances given")
            est = estimate(a.rata, path, r["method"])
            r["estimated_s"], r["estimated_bytes"] = est["seconds"], est["bytes"]
    for r in rows:
        for k in ("estimated_s", "measured_s", "estimated_bytes", "peak_rss_bytes"):
            r[k] = float(r[k])
    write(a.out, rows)
    summary(rows, list(dict.fromkeys(r["method"] for r in rows)))


def write(out, rows):
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def summary(rows, methods):
    print("| method | runs | measured / estimated s: min | median | max | peak / estimated bytes: min | max |")
    print("|---|---|---|---|---|---|---|")
    for m in methods:
        r = [x for x in rows if x["method"] == m]
        if not r:
            continue
        t = sorted(x["measured_s"] / x["estimated_s"] for x in r)
        b = sorted(x["peak_rss_bytes"] / x["estimated_bytes"] for x in r)
        print(f"| {m} | {len(r)} | {t[0]:.2f} | {t[len(t) // 2]:.2f} | {t[-1]:.2f} | "
              f"{b[0]:.2f} | {b[-1]:.2f} |")


if __name__ == "__main__":
    main()
