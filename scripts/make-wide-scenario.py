#!/usr/bin/env python3
"""Writes scenarios/wide-<S>x<U>x<M>.json: the widest inputs a scenario may have (64
species, 64 traits, 64 tasks by default), 10 robots a species, means U(0, 2) and variances
U(0, 1) per species and trait, each requirement 0.8 x a fair share of the expected
capacity x U(0.5, 1.5). What `rata solve --method greedy` is timed on for wide inputs.

Usage: scripts/make-wide-scenario.py [SPECIES TRAITS TASKS] [--seed N]"""
import json
import random
import sys

args = [a for a in sys.argv[1:] if not a.startswith("--")]
seed = int(sys.argv[sys.argv.index("--seed") + 1]) if "--seed" in sys.argv else 64
if "--seed" in sys.argv:
    args.remove(str(seed))
S, U, M = (int(a) for a in args) if args else (64, 64, 64)
random.seed(seed)
species = [{"name": f"species-{s + 1}", "count": 10,
            "mean": [round(random.uniform(0, 2), 3) for _ in range(U)],
            "variance": [round(random.uniform(0, 1), 3) for _ in range(U)]} for s in range(S)]
capacity = [sum(sp["count"] * sp["mean"][u] for sp in species) for u in range(U)]
tasks = [{"name": f"task-{m + 1}",
          "requirement": [round(0.8 * capacity[u] / M * random.uniform(0.5, 1.5), 3) for u in range(U)]}
         for m in range(M)]
name = f"wide-{S}x{U}x{M}"
doc = {"name": name, "traits": [f"trait-{u + 1}" for u in range(U)],
       "variance_model": "independent", "species": species, "tasks": tasks}
with open(f"scenarios/{name}.json", "w") as f:
    json.dump(doc, f, indent=1)
    f.write("\n")
print(f"scenarios/{name}.json")
