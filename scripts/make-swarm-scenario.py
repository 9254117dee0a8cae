#!/usr/bin/env python3
"""Writes scenarios/swarm-<robots>x5x3.toml: a contested benchmark scenario for the swarm
(4 species, 5 tasks, 3 traits; requirements take about 85% of the swarm's expected capacity).
With a second argument of 3, the first three species only: scenarios/swarm-<robots>x5x3-3sp.toml.

Usage: scripts/make-swarm-scenario.py ROBOTS [SPECIES]"""
import random
import sys

robots = int(sys.argv[1]) if len(sys.argv) > 1 else 100
species = int(sys.argv[2]) if len(sys.argv) > 2 else 4
assert species in (3, 4), "3 or 4 species"
random.seed(robots if species == 4 else robots * 1000 + species)
per = robots // species
means = [[3.0, 1.0, 0.5], [1.0, 3.0, 0.5], [0.5, 1.0, 3.0], [1.5, 1.5, 1.5]][:species]
name = f"swarm-{robots}x5x3" + ("" if species == 4 else f"-{species}sp")
shares = [[20, 10, 5], [5, 22, 8], [6, 8, 20], [12, 12, 12], [15, 5, 10]]
capacity = [per * sum(m[u] for m in means) for u in range(3)]
lines = [
    f"# {robots} robots ({species} species), 5 tasks, 3 traits: a contested swarm benchmark.",
    "# Written by scripts/make-swarm-scenario.py; requirements take ~85% of expected capacity.",
    f'name = "{name}"',
    'traits = ["speed", "payload", "sensing"]',
    'variance_model = "independent"',
    "",
]
for k, m in enumerate(means):
    var = [round(random.uniform(0.2, 1.5), 2) for _ in m]
    lines += ["[[species]]", f'name = "species-{k + 1}"', f"count = {per}", f"mean = {m}", f"variance = {var}", ""]
for j, s in enumerate(shares):
    req = [round(0.85 * capacity[u] * s[u] / sum(x[u] for x in shares), 2) for u in range(3)]
    lines += ["[[tasks]]", f'name = "task-{j + 1}"', f"requirement = {req}", ""]
with open(f"scenarios/{name}.toml", "w") as f:
    f.write("\n".join(lines))
