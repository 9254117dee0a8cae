#!/usr/bin/env bash
# The two-terminal `rata run --attach` example, as one script.
#   terminal 1:  rata run --attach          (the auctioneer: prints one command per robot)
#   terminal 2:  each printed rata-agent line, run as is (one robot process each)
# Here terminal 1 runs in the background and terminal 2's lines are read from its output.
# Usage: scripts/attach-example.sh [DIR with rata and rata-agent]   (default target/release)
# Exits with the auctioneer's status; prints its report.
set -euo pipefail
bin=${1:-"$(dirname "$0")/../target/release"}
export PATH="$(cd "$bin" && pwd):$PATH"
dir=$(mktemp -d)                      # private (0700): the auctioneer's messages
auctioneer=
cleanup() {
  [ -n "$auctioneer" ] && kill -INT "$auctioneer" 2>/dev/null || true
  rm -rf "$dir"
}
trap cleanup EXIT

# Terminal 1.
rata run --attach >"$dir/report" 2>"$dir/terminal-1" &
auctioneer=$!
for _ in $(seq 300); do
  grep -q "is listening" "$dir/terminal-1" && break
  kill -0 "$auctioneer" 2>/dev/null || break
  sleep 0.1
done
if ! grep -q "is listening" "$dir/terminal-1"; then
  cat "$dir/terminal-1" >&2
  echo "attach-example: the auctioneer did not start listening" >&2
  exit 1
fi

# Terminal 2: every robot, started with the line terminal 1 printed for it.
robots=()
while read -r line; do
  $line &
  robots+=("$!")
done < <(grep '^  rata-agent ' "$dir/terminal-1")
echo "attach-example: started ${#robots[@]} robots by hand" >&2

status=0
wait "$auctioneer" || status=$?
auctioneer=
for r in "${robots[@]}"; do wait "$r" || true; done
cat "$dir/report"
exit "$status"
