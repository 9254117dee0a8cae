#!/usr/bin/env bash
# A swarm over K emulated hosts on this machine: the auctioneer (`rata run --hosts K`) on a
# host of its own, and on each of K more a gateway (`rata host`) serving its block of the
# robots over iceoryx2. Each host is a network namespace and a mount namespace with its own
# /dev/shm (no shared memory crosses hosts), linked by a veth pair to a bridge in a
# namespace of its own; zenoh over TCP between the hosts. Prints `rata run --json` on
# stdout; exits with rata's status (1 too if a gateway failed where the run did not).
#
#   scripts/hosts.sh [--hosts K] [--shm SIZE] [--delay MS] [--kill-gateway H@MS]
#                    [--stop-gateway H@MS+MS] [--cut-host H@MS] [--small-shm H]
#                    [--forge-host H] [--stats FILE]
#                    [--logs DIR] [-- EXTRA RATA RUN FLAGS]
#
# --kill-gateway H@MS SIGKILLs host H's gateway MS ms after the gateways start, and
# --cut-host H@MS sets its link down then (faults); --stop-gateway H@MS+HOLD freezes it
# (SIGSTOP) then and thaws it (SIGCONT) HOLD ms later, or once the run has ended. --delay adds tc netem on every host's
# link, where the kernel has it. --stats FILE writes, every second of the run, the
# auctioneer's PSS and per host the gateway's and its robots' PSS and /dev/shm in use (TSV);
# --logs DIR keeps each gateway's standard error there. Faults of a host H (counted from 0,
# the gateways' numbering): --small-shm gives it 64 kB of /dev/shm (its gateway's preflight
# refuses), --forge-host starts its gateway with a wrong host key (what it says itself is
# rejected).
# Needs root and a build with the zenoh feature:
#   cargo build --release --workspace --features rata-core/zenoh
# Exit 77 (skip) when not root. Everything made here (namespaces, links, the bridge, the
# plans' directory) is removed on exit, also on failure or Ctrl-C.
set -euo pipefail
cd "$(dirname "$0")/.."
hosts=3 shm=512m delay="" kill_gw="" stop_gw="" cut="" stats="" logs="" small="" forge="" extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --hosts) hosts="$2"; shift 2;;
    --shm) shm="$2"; shift 2;;
    --delay) delay="$2"; shift 2;;
    --kill-gateway) kill_gw="$2"; shift 2;;
    --stop-gateway) stop_gw="$2"; shift 2;;
    --cut-host) cut="$2"; shift 2;;
    --stats) stats="$2"; shift 2;;
    --logs) logs="$2"; shift 2;;
    --small-shm) small="$2"; shift 2;;
    --forge-host) forge="$2"; shift 2;;
    --) shift; extra=("$@"); break;;
    *) echo "hosts: unknown argument $1" >&2; exit 2;;
  esac
done
if [ "$(id -u)" != 0 ]; then
  echo "hosts: needs root for namespaces (skipped)" >&2
  exit 77
fi
rata="$(realpath "${RATA:-target/release/rata}")"
tag="rh$$"                        # short: interface names are at most 15 bytes
bridge_ns="${tag}n" br="${tag}br"
work="$(mktemp -d)"               # 0700: the plans hold keys
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  for h in $(seq 0 "$hosts"); do ip netns del "${tag}h$h" 2>/dev/null || true; done
  ip netns del "$bridge_ns" 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT INT TERM
ip netns add "$bridge_ns"
ip -n "$bridge_ns" link add "$br" type bridge
ip -n "$bridge_ns" link set "$br" up
# Host 0 is the auctioneer's; hosts 1..K serve robots (their gateway's host h-1).
for h in $(seq 0 "$hosts"); do
  ns="${tag}h$h"
  ip netns add "$ns"
  ip link add "${tag}v$h" type veth peer name "${tag}p$h"
  ip link set "${tag}v$h" netns "$ns"
  ip link set "${tag}p$h" netns "$bridge_ns"
  ip -n "$bridge_ns" link set "${tag}p$h" master "$br" up
  ip -n "$ns" addr add "169.254.78.$((h + 1))/24" dev "${tag}v$h"
  ip -n "$ns" link set lo up
  ip -n "$ns" link set "${tag}v$h" up
  if [ -n "$delay" ]; then
    ip netns exec "$ns" tc qdisc add dev "${tag}v$h" root netem delay "${delay}ms" 2>/dev/null \
      || { echo "hosts: this kernel has no tc netem (--delay skipped)" >&2; exit 77; }
  fi
done
# A command on host h, with the host's own /dev/shm (and so its own rata directory in it).
on_host() {
  local h="$1" size="$shm"; shift
  [ "$small" != "$((h - 1))" ] || size=64k
  ip netns exec "${tag}h$h" unshare -m --propagation private sh -c \
    "mount -t tmpfs -o size=$size,mode=1777 tmpfs /dev/shm && exec \"\$@\"" sh "$@"
}
port=$((20000 + $$ % 20000))
on_host 0 "$rata" run --transport zenoh --hosts "$hosts" --host-plans "$work" \
  --listen "tcp/169.254.78.1:$port" --json "${extra[@]}" > "$work/run.json" &
auctioneer=$!
pids+=("$auctioneer")
for _ in $(seq 600); do
  [ "$(ls "$work"/*-host-*.json 2>/dev/null | wc -l)" = "$hosts" ] && break
  kill -0 "$auctioneer" 2>/dev/null || break
  sleep 0.05
done
gateways=()
for g in $(seq 0 $((hosts - 1))); do
  plan="$(ls "$work"/*-host-"$g".json 2>/dev/null || true)"
  [ -n "$plan" ] || { echo "hosts: no plan for host $g" >&2; break; }
  if [ "$forge" = "$g" ]; then
    python3 -c 'import json, sys; p = json.load(open(sys.argv[1])); p["host_key"] = "0" * 64; json.dump(p, open(sys.argv[1], "w"))' "$plan"
  fi
  on_host $((g + 1)) "$rata" host --plan "$plan" 2> "$work/gateway-$g.err" &
  gateways+=($!)
  pids+=($!)
done
fault() { # H@MS, then what to do to host H
  local at="${1#*@}" h="${1%@*}"
  sleep "$(awk "BEGIN { print $at / 1000 }")"
  "$2" "$h"
}
kill_gateway() { pkill -9 -f -- "--plan $work/[^ ]*-host-$1.json" || true; }
stop_gateway() { pkill -STOP -f -- "--plan $work/[^ ]*-host-$1.json" || true; }
thaw_gateway() { pkill -CONT -f -- "--plan $work/[^ ]*-host-$1.json" || true; }
cut_host() { ip -n "${tag}h$(( $1 + 1 ))" link set "${tag}v$(( $1 + 1 ))" down; }
[ -z "$kill_gw" ] || { fault "$kill_gw" kill_gateway & pids+=($!); }
[ -z "$cut" ] || { fault "$cut" cut_host & pids+=($!); }
if [ -n "$stop_gw" ]; then
  ( fault "${stop_gw%+*}" stop_gateway
    sleep "$(awk "BEGIN { print ${stop_gw#*+} / 1000 }")"
    thaw_gateway "${stop_gw%@*}" ) &
  thaw=$!
  pids+=("$thaw")
fi
sample() { # the label, then per host: the gateway's PSS, its robots', /dev/shm used (kB)
  for g in "${!gateways[@]}"; do
    local gw; gw="$(pgrep -f -- "--plan $work/[^ ]*-host-$g.json" | head -1)" || continue
    local me robots shm_kb
    me="$(awk '/^Pss:/ { s += $2 } END { print s + 0 }' "/proc/$gw/smaps_rollup" 2>/dev/null || echo 0)"
    robots="$(for c in $(pgrep -P "$gw"); do awk '/^Pss:/ { print $2 }' "/proc/$c/smaps_rollup" 2>/dev/null; done | awk '{ s += $1; n++ } END { printf "%d\t%d", s, n }')"
    shm_kb="$(nsenter -t "$gw" -m df -k /dev/shm 2>/dev/null | awk 'NR == 2 { print $3 }')" || continue
    printf '%s\t%s\t%s\t%s\t%s\n' "$1" "$g" "$me" "$robots" "$shm_kb"
  done
}
if [ -n "$stats" ]; then
  printf 's\thost\tgateway_pss_kb\trobots_pss_kb\trobots\tshm_kb\n' > "$stats"
  t0=$(date +%s)
  ( while kill -0 "$auctioneer" 2>/dev/null; do
      t=$(( $(date +%s) - t0 ))
      a_pss="$(awk '/^Pss:/ { s += $2 } END { print s + 0 }' "/proc/$auctioneer/smaps_rollup" 2>/dev/null || echo 0)"
      printf '%s\tauctioneer\t%s\t0\t0\t0\n' "$t" "$a_pss"
      sample "$t"
      sleep 1
    done >> "$stats" ) &
  pids+=($!)
fi
set +e
wait "$auctioneer"
status=$?
# A frozen gateway is thawed once the run is over, if its hold has not run out.
[ -z "$stop_gw" ] || { kill "$thaw" 2>/dev/null; thaw_gateway "${stop_gw%@*}"; }
worst=0
for g in "${!gateways[@]}"; do
  wait "${gateways[$g]}"
  s=$?
  [ "$s" = 0 ] || echo "hosts: gateway $g exited $s: $(tail -1 "$work/gateway-$g.err")" >&2
  # The host a fault was made on fails as it should; any other failing fails the run.
  [ "$s" = 0 ] || [ "$g" = "${kill_gw%@*}" ] || [ "$g" = "${cut%@*}" ] || [ "$g" = "${stop_gw%@*}" ] || [ "$g" = "$small" ] || worst=1
done
set -e
[ -z "$logs" ] || { mkdir -p "$logs"; cp "$work"/gateway-*.err "$logs"/; }
cat "$work/run.json"
[ "$status" != 0 ] || status=$worst
exit "$status"
