#!/usr/bin/env bash
# The default swarm across two emulated hosts: the auctioneer (`rata run`) in one network
# namespace, its robots in another, joined by a veth pair with link-local addresses, over
# zenoh. Prints `rata run --json` on stdout; exits with rata's status.
#
#   scripts/netns-swarm.sh [--delay MS] [--loss PCT] [-- EXTRA RATA RUN FLAGS]
#
# --delay/--loss add tc netem on the robots' end of the link (every packet they send);
# where the kernel has no netem, --delay goes through scripts/delay-proxy.py instead (a
# relay in the robots' namespace delaying every byte each way) and --loss is skipped.
# Needs root (namespaces) and a build with the zenoh feature:
#   cargo build --release --workspace --features rata-core/zenoh
# Exit 77 (skip) when not root. Traffic stays on the veth pair inside the namespaces made
# here; they, the pair and the wrapper are removed on exit, also on failure or Ctrl-C.
set -euo pipefail
cd "$(dirname "$0")/.."
delay="" loss="" extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --delay) delay="$2"; shift 2;;
    --loss) loss="$2"; shift 2;;
    --) shift; extra=("$@"); break;;
    *) echo "netns-swarm: unknown argument $1" >&2; exit 2;;
  esac
done
if [ "$(id -u)" != 0 ]; then
  echo "netns-swarm: needs root for network namespaces (skipped)" >&2
  exit 77
fi
rata="${RATA:-target/release/rata}"
# NETNS_AGENT: the robot executable run inside the namespace (tests: a wrapper of rata-agent).
agent="${NETNS_AGENT:-$(dirname "$rata")/rata-agent}"
tag="rt$$"                       # short: interface names are at most 15 bytes
a="${tag}a" b="${tag}b" va="${tag}va" vb="${tag}vb"
wrapper="$(mktemp -d)/robot-in-$b"
proxy=""
cleanup() {
  [ -z "$proxy" ] || kill "$proxy" 2>/dev/null || true
  ip netns del "$a" 2>/dev/null || true
  ip netns del "$b" 2>/dev/null || true
  rm -rf "$(dirname "$wrapper")"
}
trap cleanup EXIT INT TERM
ip netns add "$a"
ip netns add "$b"
ip link add "$va" type veth peer name "$vb"
ip link set "$va" netns "$a"
ip link set "$vb" netns "$b"
ip -n "$a" addr add 169.254.77.1/30 dev "$va"
ip -n "$b" addr add 169.254.77.2/30 dev "$vb"
for ns in "$a" "$b"; do ip -n "$ns" link set lo up; done
ip -n "$a" link set "$va" up
ip -n "$b" link set "$vb" up
port=$((20000 + $$ % 20000))
connect="tcp/169.254.77.1:$port"
if [ -n "$delay$loss" ]; then
  if ! ip netns exec "$b" tc qdisc add dev "$vb" root netem ${delay:+delay "${delay}ms"} ${loss:+loss "${loss}%"} 2>/dev/null; then
    if [ -n "$loss" ]; then
      echo "netns-swarm: this kernel has no tc netem (sch_netem) for --loss (skipped)" >&2
      exit 77
    fi
    # No netem: the robots reach the auctioneer through a relay in their own namespace
    # that delays every byte by --delay in each direction (scripts/delay-proxy.py).
    echo "netns-swarm: no tc netem here; delaying ${delay} ms each way in user space" >&2
    ip netns exec "$b" python3 scripts/delay-proxy.py 127.0.0.1 $((port + 1)) 169.254.77.1 "$port" "$delay" > "$(dirname "$wrapper")/proxy.out" &
    proxy=$!
    for _ in $(seq 100); do grep -q ready "$(dirname "$wrapper")/proxy.out" 2>/dev/null && break; sleep 0.05; done
    connect="tcp/127.0.0.1:$((port + 1))"
  fi
fi
# Each robot the auctioneer spawns is started inside the robots' namespace (ip netns exec
# execs it: it stays the auctioneer's child, reaped and watched as any robot).
agent_abs="$(cd "$(dirname "$agent")" && pwd)/$(basename "$agent")"
printf '#!/bin/sh\nexec ip netns exec %s %s "$@"\n' "$b" "$agent_abs" > "$wrapper"
chmod 700 "$wrapper"
set +e
RATA_AGENT="$wrapper" ip netns exec "$a" "$rata" run --transport zenoh \
  --listen "tcp/169.254.77.1:$port" --connect "$connect" --json "${extra[@]}"
status=$?
set -e
exit $status
