#!/bin/bash
# Focused exchange rounds against the build before them, over iceoryx2, in turn.
# usage: ab.sh BEFORE_DIR AFTER_DIR > runs.csv  (each dir holds a rata and a rata-agent)
# Measured knowledge at 500, 1000 and 2000 robots, prior knowledge at 1000 (unchanged).
set -e
before=$1; after=$2
echo "build,robots,knowledge,repeat,rounds,restarts,exchange_rounds,exchange_bidders,auction_s,exchange_round_us,min_success,messages,peak_shm_mb"
for case in "500 measured 3" "1000 measured 3" "2000 measured 1" "1000 prior 1"; do
  set -- $case
  n=$1; k=$2; reps=$3
  for r in $(seq 1 "$reps"); do
    for b in before after; do
      dir=$before; [ "$b" = after ] && dir=$after
      out=$(bash -c "ulimit -n 20000; $dir/rata run --scenario scenarios/swarm-${n}x5x3.toml --knowledge $k --no-optimum --json")
      echo "$out" | python3 -c "
import json, sys
d = json.load(sys.stdin)
x = d['round_cost']['exchange'] or d['round_cost']
print(','.join(str(v) for v in ['$b', $n, '$k', $r, d['rounds'], d['restarts'], x['rounds'],
      round(x['mean_bidders'], 1), round(d['timings']['auction_s'], 3), round(x['mean_us']),
      d['min_success'], d['messages'], round(d['usage']['peak_shm_mb'], 1)]))"
    done
  done
done
