#!/usr/bin/env bash
# The default swarm across two emulated hosts: the auctioneer (`rata run`) in one network
# namespace, its robots in another, joined by a veth pair with link-local addresses, over
# zenoh. Prints `rata run --json` on stdout; exits with rata's status.
#
#   scripts/netns-swarm.sh [--delay MS] [--loss PCT] [-- EXTRA RATA RUN FLAGS]
#
# --delay/--loss add tc netem on the robots' end of the link (every packet they send).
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
cleanup() {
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
if [ -n "$delay$loss" ]; then
  if ! ip netns exec "$b" tc qdisc add dev "$vb" root netem ${delay:+delay "${delay}ms"} ${loss:+loss "${loss}%"}; then
    echo "netns-swarm: this kernel has no tc netem (sch_netem) for --delay/--loss (skipped)" >&2
    exit 77
  fi
fi
# Each robot the auctioneer spawns is started inside the robots' namespace (ip netns exec
# execs it: it stays the auctioneer's child, reaped and watched as any robot).
agent_abs="$(cd "$(dirname "$agent")" && pwd)/$(basename "$agent")"
printf '#!/bin/sh\nexec ip netns exec %s %s "$@"\n' "$b" "$agent_abs" > "$wrapper"
chmod 700 "$wrapper"
port=$((20000 + $$ % 20000))
set +e
RATA_AGENT="$wrapper" ip netns exec "$a" "$rata" run --transport zenoh \
  --listen "tcp/169.254.77.1:$port" --json "${extra[@]}"
status=$?
set -e
exit $status
