#!/usr/bin/env bash
# Instructions per greedy decision, counted by callgrind (repeatable, unlike time):
# the difference between runs of 1001 and 1 decisions, divided by 1000, so that
# set-up (building and encoding the random policy) cancels out.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p taac-infer --example decide_loop
bin=target/release/examples/decide_loop
count() {
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bin" "$1" "$2" 2>&1 \
    | sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
echo "| hidden | instructions per decision |"
echo "|---|---|"
for w in 64 256; do
  a=$(count "$w" 1)
  b=$(count "$w" 1001)
  echo "| ($w, $w) | $(( (b - a) / 1000 )) |"
done
