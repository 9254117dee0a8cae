#!/usr/bin/env python3
"""Writes scenarios/swarm-<robots>x5x3.toml: a contested benchmark scenario for the swarm
(4 species, 5 tasks, 3 traits; requirements take about 85% of the swarm's expected capacity)."""
import random
import sys

robots = int(sys.argv[1]) if len(sys.argv) > 1 else 100
random.seed(robots)
per = robots // 4
means = [[3.0, 1.0, 0.5], [1.0, 3.0, 0.5], [0.5, 1.0, 3.0], [1.5, 1.5, 1.5]]
shares = [[20, 10, 5], [5, 22, 8], [6, 8, 20], [12, 12, 12], [15, 5, 10]]
capacity = [per * sum(m[u] for m in means) for u in range(3)]
lines = [
    f"# {robots} robots (4 species), 5 tasks, 3 traits: a contested swarm benchmark.",
    "# Written by scripts/make-swarm-scenario.py; requirements take ~85% of expected capacity.",
    f'name = "swarm-{robots}x5x3"',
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
with open(f"scenarios/swarm-{robots}x5x3.toml", "w") as f:
    f.write("\n".join(lines))
