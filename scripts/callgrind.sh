#!/usr/bin/env bash
# Instructions per greedy decision, counted by callgrind (repeatable, unlike time):
# the difference between runs of 1001 and 1 decisions, divided by 1000, so that
# set-up (building and encoding the random policy) cancels out.
# With arguments, counts the decisions of those policy files instead:
#   scripts/callgrind.sh runs/mcc-taac-0/policy.taac
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p taac-infer --example decide_loop
bin=target/release/examples/decide_loop
count() {
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bin" "$1" "$2" 2>&1 \
    | sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
echo "| policy | instructions per decision |"
echo "|---|---|"
if [ $# -gt 0 ]; then
  for file in "$@"; do
    a=$(count "$file" 1)
    b=$(count "$file" 1001)
    echo "| $file | $(( (b - a) / 1000 )) |"
  done
  exit 0
fi
for w in 64 256; do
  a=$(count "$w" 1)
  b=$(count "$w" 1001)
  echo "| random ($w, $w) | $(( (b - a) / 1000 )) |"
done
