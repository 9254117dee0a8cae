#!/usr/bin/env python3
"""Missions at swarm scale, over iceoryx2, one mission at a time. Four parts:

- kill10:   10% of swarm-1000x5x3 killed at once, one seed per mission: the repair's time
            and messages over the first auction's (from scratch, on the whole swarm, in the
            same run), and the repair's min success over the reference's;
- join100:  100 robots join a running 1000-robot swarm: from the event to every robot's
            confirmation of the repaired allocation (their processes spawned, registered,
            the roster revised, the repair);
- long2000: ten mixed events at 2000 robots (no joins: a mission has at most 2000 robots,
            lost ones included), then whether any robot process or file of the run is left;
- kill1:    one robot's process killed from outside while a 1000-robot swarm holds (a
            fault, not an event): from the death to the confirmed repair, against the
            repair's own time (the report's fault row, placed on this clock by
            `first_allocation_clock_ns`).

Prints a markdown section per part; --out DIR keeps every mission's JSON.

Usage: scripts/mission-targets.py [--parts kill10,join100,long2000,kill1] [--seeds 20]
                                  [--rata target/release/rata] [--out DIR]
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def mission(rata, args, out, name, env=None):
    """Runs `rata mission ARGS --json`: (exit status, report, seconds)."""
    started = time.monotonic()
    p = subprocess.run([rata, "mission", *args, "--json"], capture_output=True, text=True,
                       env=env)
    seconds = time.monotonic() - started
    report = json.loads(p.stdout) if p.stdout.strip() else None
    if out:
        (out / f"{name}.json").write_text(p.stdout)
    if p.returncode != 0:
        print(f"  {name}: exit {p.returncode}: {p.stderr.strip().splitlines()[-1:]}",
              file=sys.stderr)
    return p.returncode, report, seconds


def leftovers(run):
    """Robot processes and shared-memory files of run `run` (hex id) still there."""
    procs = subprocess.run(["pgrep", "-f", "--", f"--run {run}"], capture_output=True, text=True)
    files = [f for f in os.listdir("/dev/shm") if run[-8:] in f]
    return len(procs.stdout.split()), len(files)


def held_ratio(h, r):
    """The held allocation's min success over the reference's."""
    ln, ref = h.get("min_log_success"), r["reference_ln"]
    if ln is None or ref is None:
        return "-"
    return f"{math.exp(ln - ref):.4f}"


def kill10(rata, seeds, out):
    sc = str(REPO / "scenarios/swarm-1000x5x3.toml")
    rows = []
    for seed in range(seeds):
        code, v, _ = mission(rata, ["--scenario", sc, "--attrition", "0.1", "--waves", "1",
                                    "--seed", str(seed)], out, f"kill10-seed{seed}")
        if v is None or not v["events"] or v["events"][0]["repair"] is None:
            rows.append((seed, None))
            continue
        start, e = v["start"]["repair"], v["events"][0]
        rows.append((seed, {
            "code": code,
            "first_s": start["seconds"], "first_msgs": start["messages"],
            "repair_s": e["repair"]["seconds"], "repair_msgs": e["repair"]["messages"],
            "moved": e["repair"]["moved"], "ratio": e["ratio"],
            "rounds": e["repair"]["rounds"], "scratch_rounds": e["from_scratch"]["rounds"],
            "held": e["repair"]["held"],
            "reference_ln": (e["reference"] or {}).get("min_log_success"),
            "reached": (e["reference"] or {}).get("reached"),
        }))
    print("## 10% of swarm-1000x5x3 killed at once\n")
    print("| seed | first auction s | held s | held time ratio | held msgs ratio | held rounds | held moved | held to reference | repair s | time ratio | first msgs | repair msgs | msgs ratio | repair rounds | from-scratch rounds | moved | ratio to reference |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    ok = [r for _, r in rows if r]
    for seed, r in rows:
        if r is None:
            print(f"| {seed} | failed | | | | | | | | | |")
            continue
        ratio = "-" if r["ratio"] is None else f"{r['ratio']:.4f} ({r['reached']})"
        h = r["held"] or {"seconds": r["repair_s"], "messages": r["repair_msgs"],
                          "rounds": r["rounds"], "moved": r["moved"]}
        print(f"| {seed} | {r['first_s']:.3f} | {h['seconds']:.3f} | "
              f"{h['seconds'] / r['first_s']:.3f} | {h['messages'] / r['first_msgs']:.3f} | "
              f"{h['rounds']} | {h['moved']} | {held_ratio(h, r)} | {r['repair_s']:.3f} | "
              f"{r['repair_s'] / r['first_s']:.3f} | {r['first_msgs']} | {r['repair_msgs']} | "
              f"{r['repair_msgs'] / r['first_msgs']:.3f} | {r['rounds']} | {r['scratch_rounds']} | "
              f"{r['moved']} | {ratio} |")
    if ok:
        ratios = [r["ratio"] for r in ok if r["ratio"] is not None]
        held = [r["held"] for r in ok if r["held"]]
        if held:
            print(f"\nHeld (every robot confirmed the warm allocation): time ratio at most "
                  f"{max(h['seconds'] / r['first_s'] for r, h in zip(ok, held)):.3f}, "
                  f"messages ratio at most "
                  f"{max(h['messages'] / r['first_msgs'] for r, h in zip(ok, held)):.3f}.")
        print(f"\n{len(ok)} of {seeds} missions played; time ratio at most "
              f"{max(r['repair_s'] / r['first_s'] for r in ok):.3f}, messages ratio at most "
              f"{max(r['repair_msgs'] / r['first_msgs'] for r in ok):.3f}; min success at "
              f"least 0.99 of the reference on {sum(x >= 0.99 for x in ratios)} of "
              f"{len(ratios)}, lowest {min(ratios):.4f}.\n")


def write_mission(path, scenario, seed, events):
    lines = [f'scenario = "{scenario}"', f"seed = {seed}"]
    for e in events:
        lines.append("[[event]]")
        for k, v in e.items():
            # (A requirement is an inline table, written as it is.)
            raw = not isinstance(v, str) or k == "requirement"
            lines.append(f"{k} = {v if raw else json.dumps(v)}")
    path.write_text("\n".join(lines) + "\n")


def join100(rata, out, tmp):
    path = tmp / "join100.toml"
    write_mission(path, REPO / "scenarios/swarm-1000x5x3.toml", 1,
                  [{"kind": "join", "species": "species-2", "count": 100}])
    code, v, _ = mission(rata, [str(path)], out, "join100")
    e = v["events"][0]
    print("## 100 robots join a running 1000-robot swarm\n")
    print(f"exit {code}; {e['robots']} robots after; from the event to every robot's "
          f"confirmation {e['repair']['seconds']:.3f} s, {e['repair']['rounds']} rounds, "
          f"{e['repair']['messages']} messages, {e['repair']['moved']} moved; ratio to the "
          f"reference {e['ratio']}.\n")


def long2000(rata, out, tmp):
    path = tmp / "long2000.toml"
    events = [
        {"kind": "lose", "how": "killed", "count": 100},
        {"kind": "require", "task": "task-1", "trait": "payload", "value": 0.0},
        {"kind": "lose", "how": "leaving", "species": "species-2", "count": 50},
        {"kind": "require", "task": "task-3", "trait": "speed", "value": 150.0},
        {"kind": "add_task", "task": "extra", "requirement": "{ sensing = 20.0 }"},
        {"kind": "observe", "species": "species-1", "count": 20, "noise": 0.3},
        {"kind": "lose", "how": "killed", "fraction": 0.05},
        {"kind": "remove_task", "task": "task-2"},
        {"kind": "observe", "species": "species-4", "count": 10, "noise": 0.5},
        {"kind": "lose", "how": "killed", "species": "species-3", "count": 40},
    ]
    write_mission(path, REPO / "scenarios/swarm-2000x5x3.toml", 2, events)
    run = "00000000" + os.urandom(4).hex()
    code, v, seconds = mission(rata, [str(path), "--run-id", run], out, "long2000")
    procs, files = leftovers(run)
    print("## Ten mixed events at 2000 robots\n")
    print(f"exit {code}, complete {v['complete']}, {seconds:.1f} s in all; robot processes "
          f"left {procs}, files left {files}.\n")
    print("| event | robots | repair s | moved | ratio to reference |")
    print("|---|---|---|---|---|")
    for e in v["events"]:
        r = e["repair"] or {}
        ratio = "-" if e["ratio"] is None else f"{e['ratio']:.4f} ({e['reference']['reached']})"
        print(f"| {e['label']} | {e['robots']} | {r.get('seconds', 0):.3f} | "
              f"{r.get('moved', '-')} | {ratio} |")
    print()


def kill1(rata, out, tmp):
    path = tmp / "kill1.toml"
    write_mission(path, REPO / "scenarios/swarm-1000x5x3.toml", 3,
                  [{"kind": "require", "at_ms": 5000, "task": "task-1", "trait": "payload",
                    "value": 0.0}])
    run = "00000000" + os.urandom(4).hex()
    cmd = [rata, "mission", str(path), "--run-id", run, "--json"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in p.stderr:
        if "swarm up" in line:
            break
    # The first allocation settles within a second; the event is due 5 s after it.
    time.sleep(2.5)
    victim = subprocess.run(["pgrep", "-f", "--", f"--run {run} .*--robot 17 "],
                            capture_output=True, text=True).stdout.split()
    killed_ns = time.monotonic_ns()  # CLOCK_MONOTONIC, as the report's clock
    subprocess.run(["kill", "-KILL", victim[0]])
    stdout, _ = p.communicate()
    v = json.loads(stdout)
    if out:
        (out / "kill1.json").write_text(stdout)
    f = v["faults"][0]
    noticed_ns = v["first_allocation_clock_ns"] + f["noticed_ms"] * 1e6
    to_notice = (noticed_ns - killed_ns) / 1e9
    repair = f["repair"]["seconds"]
    print("## One robot killed from outside while 1000 robots hold\n")
    print(f"exit {p.returncode}; lost {f['lost']}; from the death to the repair noticed "
          f"{to_notice * 1e3:.1f} ms, the repair {repair * 1e3:.1f} ms "
          f"({f['repair']['rounds']} rounds, {f['repair']['moved']} moved): death to "
          f"confirmed repair {(to_notice + repair) / repair:.2f}x the repair's own time.\n")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--parts", default="kill10,join100,long2000,kill1")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--rata", default=str(REPO / "target/release/rata"))
    ap.add_argument("--out", type=Path)
    a = ap.parse_args()
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
    parts = a.parts.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if "kill10" in parts:
            kill10(a.rata, a.seeds, a.out)
        if "join100" in parts:
            join100(a.rata, a.out, tmp)
        if "long2000" in parts:
            long2000(a.rata, a.out, tmp)
        if "kill1" in parts:
            kill1(a.rata, a.out, tmp)


if __name__ == "__main__":
    main()
