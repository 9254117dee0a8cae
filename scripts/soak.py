#!/usr/bin/env python3
"""Soak: many `rata run`s over iceoryx2 (100 to 500 robots) with a random fault each, at a
random moment, and a check that every run ends in the truth.

Faults: none; a robot SIGKILLed; one to three robots SIGSTOPped (continued later, or never);
the auctioneer SIGSTOPped past the bid timeout, then continued; a robot slowed with
--bid-delay-ms (under or over the bid timeout); a /dev/shm too small for the swarm (a private
tmpfs); a /dev/shm filled by another process while the robots start.

Checks, per run: the exit status agrees with the verdict (0 exactly when `complete`; a
refusal prints no report and exits 1); no process of the run and no file of it is left; and
the allocation counts no robot that did not confirm it (no assigned robot among the
dropped, and every coalition member's true traits known, i.e. acknowledged).

Needs root (mount namespaces for the /dev/shm faults). Not part of the test suite: 500 runs
take about half an hour on 2 cores.

Usage: scripts/soak.py [--runs 500] [--seed 1] [--rata target/release/rata] [--out soak.json]
"""
import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
SCENARIOS = {  # robots: file
    100: "scenarios/swarm-100x5x3.toml",
    200: "scenarios/swarm-200x5x3.toml",
    201: "scenarios/swarm-201x5x3-3sp.toml",
    500: "scenarios/swarm-500x5x3.toml",
}
FAULTS = ["none", "kill", "stop-robots", "stop-auctioneer", "slow-robot", "small-shm",
          "fill-shm"]
LIMIT = 300  # seconds a run may take before it counts as hung


def shm_needed(n):
    """The run's own estimate (rata_core::swarm::preflight::shm_needed)."""
    return 43_000 * n + n * n * 19 // 10 + 560 * n


def robots_of(run):
    out = subprocess.run(["pgrep", "-f", "--", f"--run {run} "], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]


def files_of(run):
    """Files of the run in /dev/shm and under the user's directory (iceoryx2's, and locks)."""
    tag = f"_{run}_"
    left = []
    for root, _, files in os.walk("/dev/shm"):
        left += [os.path.join(root, f) for f in files if tag in f or f.startswith(run)]
    return left


def signal_robots(run, rng, count, sig):
    pids = robots_of(run)
    chosen = rng.sample(pids, min(count, len(pids))) if pids else []
    for p in chosen:
        try:
            os.kill(p, sig)
        except ProcessLookupError:
            pass
    return chosen


def check_report(code, stdout, stderr):
    """Problems with what a run said about itself (empty list: it told the truth)."""
    problems = []
    if not stdout.strip():
        if code == 0:
            problems.append("exit 0 without a report")
        if "error:" not in stderr:
            problems.append("no report and no error on stderr")
        return problems, "refused"
    v = json.loads(stdout)
    verdict = v["verdict"] if isinstance(v["verdict"], str) else next(iter(v["verdict"]))
    if (code == 0) != (verdict == "complete"):
        problems.append(f"exit {code} with verdict {verdict}")
    dropped = {d["robot"] for d in v["dropped"]}
    assigned = [r["id"] for r in v["robots"] if r["task"] is not None]
    if dropped & set(assigned):
        problems.append(f"dropped robots in the allocation: {sorted(dropped & set(assigned))}")
    total = sum(sum(row) for row in v["assignment"])
    if total != len(assigned):
        problems.append(f"assignment counts {total} robots, the robots list {len(assigned)}")
    if verdict in ("complete", "degraded") and None in v["ground_truth"]["task_met"]:
        problems.append("a coalition member never acknowledged the allocation")
    return problems, verdict


def one_run(i, rng, rata, work):
    n = rng.choice(sorted(SCENARIOS))
    fault = rng.choice(FAULTS)
    run = f"{0x50a_0000_0000_0000 + i:016x}"
    args = [rata, "run", "--scenario", str(REPO / SCENARIOS[n]), "--run-id", run,
            "--no-optimum", "--json"]
    env = dict(os.environ)
    moment = rng.uniform(0.05, 1.5)
    note = ""
    if fault == "slow-robot":
        # Under the bid timeout (every bid 50 ms late: the auction takes up to a minute of
        # rounds) or over it (dropped at its first bid).
        victim, delay = rng.randrange(n), rng.choice([50, 1500])
        wrapper = work / f"slow-{i}.sh"
        wrapper.write_text(
            "#!/bin/sh\n"
            f'case " $* " in *" --robot {victim} "*) set -- "$@" --bid-delay-ms {delay};; esac\n'
            f'exec {Path(rata).parent / "rata-agent"} "$@"\n')
        wrapper.chmod(0o700)
        env["RATA_AGENT"] = str(wrapper)
        note = f"robot {victim} delays {delay} ms"
    leftover_file = work / f"left-{i}.txt"
    if fault in ("small-shm", "fill-shm"):
        need = shm_needed(n)
        if fault == "small-shm":
            size = int(need * rng.uniform(0.25, 0.9))
            filler = ""
        else:
            # Room for the swarm at the check, then another process takes it all.
            size = int(need * 1.4)
            fill = size
            filler = (f"(sleep {moment:.2f}; head -c {fill} /dev/zero > /dev/shm/filler "
                      "2>/dev/null) & ")
        note = f"tmpfs {size // 1000} kB" + (", filled" if filler else "")
        # The mount must be in place before rata starts (`a && b & c` would run c at once).
        script = (f"mount -t tmpfs -o size={size} tmpfs /dev/shm || exit 97; {filler}"
                  f'"$@"; rc=$?; wait; rm -f /dev/shm/filler; '
                  f"find /dev/shm -type f | grep -c '_{run}_' > {leftover_file}; exit $rc")
        args = ["unshare", "-m", "sh", "-c", script, "sh"] + args
    started = time.monotonic()
    p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                         text=True, start_new_session=True)
    if fault in ("kill", "stop-robots", "stop-auctioneer"):
        time.sleep(moment)
        if fault == "kill":
            note = f"killed {signal_robots(run, rng, 1, signal.SIGKILL)}"
        elif fault == "stop-robots":
            stopped = signal_robots(run, rng, rng.randint(1, 3), signal.SIGSTOP)
            if rng.random() < 0.5:
                time.sleep(rng.uniform(0.5, 3.0))
                for q in stopped:
                    try:
                        os.kill(q, signal.SIGCONT)
                    except ProcessLookupError:
                        pass
                note = f"stopped and continued {len(stopped)}"
            else:
                note = f"stopped {len(stopped)} for good"
        else:
            pause = rng.uniform(0.5, 3.0)
            os.kill(p.pid, signal.SIGSTOP)
            time.sleep(pause)
            os.kill(p.pid, signal.SIGCONT)
            note = f"auctioneer stopped {pause:.1f} s"
    try:
        stdout, stderr = p.communicate(timeout=LIMIT)
        code = p.returncode
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        stdout, stderr = p.communicate()
        code = None
    seconds = time.monotonic() - started
    problems = []
    if code is None:
        problems.append(f"hung: killed after {LIMIT} s")
        verdict = "hung"
    else:
        problems, verdict = check_report(code, stdout, stderr)
    time.sleep(0.2)
    if robots_of(run):
        problems.append(f"processes left: {robots_of(run)}")
    left = files_of(run)
    if leftover_file.exists():
        inside = int(leftover_file.read_text().strip() or 0)
        if inside:
            left.append(f"{inside} files in the private /dev/shm")
    if left:
        problems.append(f"files left: {left[:5]}")
    return {"run": i, "robots": n, "fault": fault, "note": note, "exit": code,
            "verdict": verdict, "seconds": round(seconds, 2), "problems": problems}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=500)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--rata", default=str(REPO / "target/release/rata"))
    ap.add_argument("--out", default="soak.json")
    a = ap.parse_args()
    if os.geteuid() != 0:
        sys.exit("soak.py: needs root (private /dev/shm mounts)")
    rng = random.Random(a.seed)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.runs):
            r = one_run(i, rng, a.rata, Path(tmp))
            results.append(r)
            mark = "ok" if not r["problems"] else "FAIL " + "; ".join(r["problems"])
            print(f"{i:4} {r['robots']:4} {r['fault']:16} {r['note']:32} exit {r['exit']} "
                  f"{r['verdict']:10} {r['seconds']:6.2f} s  {mark}", flush=True)
            Path(a.out).write_text(json.dumps(results, indent=1) + "\n")
    table = {}
    for r in results:
        row = table.setdefault(r["fault"], {"runs": 0, "failed": 0, "verdicts": {}})
        row["runs"] += 1
        row["failed"] += bool(r["problems"])
        row["verdicts"][r["verdict"]] = row["verdicts"].get(r["verdict"], 0) + 1
    print("\nfault             runs  failed  verdicts")
    for fault, row in sorted(table.items()):
        verdicts = ", ".join(f"{k} {v}" for k, v in sorted(row["verdicts"].items()))
        print(f"{fault:16} {row['runs']:5} {row['failed']:7}  {verdicts}")
    failed = sum(bool(r["problems"]) for r in results)
    print(f"\n{len(results)} runs, {failed} failed")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
