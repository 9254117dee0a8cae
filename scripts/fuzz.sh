#!/usr/bin/env bash
# Coverage-guided fuzzing of the message decoders and both state machines with AFL++ on
# stable Rust (cargo afl), seeded with every frame of a real auction. Inputs that crash a
# target are copied to fuzz/found/<target>/ and the script fails; move them to
# fuzz/regressions/<target>/ once fixed (the test suite replays those).
# Usage: scripts/fuzz.sh [SECONDS per target, default 30]
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
secs=${1:-30}
if ! command -v cargo-afl >/dev/null 2>&1; then
  cargo install cargo-afl --version 0.18.2 --locked
fi
cargo afl config --build >/dev/null 2>&1 || true   # AFL++ for this toolchain (once)
cargo afl build --release --locked
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
./target/release/seeds "$work/in"
# No core dumps to wait for, no CPU governor to set, no terminal.
export AFL_I_DONT_CARE_ABOUT_MISSING_CRASHES=1 AFL_SKIP_CPUFREQ=1 AFL_NO_UI=1 AFL_NO_AFFINITY=1
status=0
afl_stat() { sed -n "s/^$1 *: *//p" "$2" 2>/dev/null | head -1; }
for target in auctioneer robot; do
  rc=0
  cargo afl fuzz -i "$work/in/$target" -o "$work/out-$target" -V "$secs" \
    "./target/release/$target" > "$work/$target.log" 2>&1 || rc=$?
  # A fuzzer that did not start, or stopped early, fuzzed nothing: that fails the run.
  stats="$work/out-$target/default/fuzzer_stats"
  ran=$(afl_stat run_time "$stats"); execs=$(afl_stat execs_done "$stats")
  if [ "$rc" -ne 0 ] || [ -z "$ran" ] || [ "$ran" -lt $((secs - 2)) ] || [ "${execs:-0}" -eq 0 ]; then
    echo "$target: the fuzzer did not run its $secs s (exit $rc, ran ${ran:-0} s, ${execs:-0} executions):" >&2
    tail -20 "$work/$target.log" >&2
    status=1
    continue
  fi
  echo "$target: ${ran} s, ${execs} executions, $(grep -a 'Statistics' "$work/$target.log" | sed 's/\x1b\[[0-9;]*m//g; s/^.*Statistics: //')"
  found=$(find "$work/out-$target/default/crashes" -name 'id:*' 2>/dev/null | wc -l)
  if [ "$found" -gt 0 ]; then
    mkdir -p "found/$target"
    cp "$work/out-$target"/default/crashes/id:* "found/$target/"
    echo "$target: $found crashing inputs, copied to fuzz/found/$target/" >&2
    status=1
  fi
done
exit $status
