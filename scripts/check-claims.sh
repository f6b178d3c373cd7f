#!/usr/bin/env bash
# The long learning claims of docs/results.md, checked: trains each claim's run (resumable: a
# finished run in runs/claims/ is not trained again) and prints PASS or FAIL against the
# claim's bar, then exits 1 if any failed. Hours on 2 cores, so a benchmark, not a test;
# CI checks the short claim (taac-train/tests/learns_pendulum.rs).
#
#   scripts/check-claims.sh            # every claim
#   scripts/check-claims.sh mcc        # one: mcc, llc
#
# The bars are the tasks' solved thresholds (Gymnasium's reward_threshold), which the
# docs/results.md's runs passed: MountainCarContinuous TAAC seed 0 scored 94.23 (bar 90),
# LunarLanderContinuous TAAC seed 0 220.84 (bar 200; needs scripts/setup-gym.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p taac-train
T=target/release/taac-train
claims=("mcc MountainCarContinuous-v0 taac 0 90" "llc gym:LunarLanderContinuous-v3 taac 0 200")
wanted=${1:-all}
failed=0
matched=0
for claim in "${claims[@]}"; do
  read -r name plant method seed bar <<<"$claim"
  [ "$wanted" = all ] || [ "$wanted" = "$name" ] || continue
  matched=1
  dir=runs/claims/$name-$method-s$seed
  if [ -f "$dir/config.json" ]; then
    $T train --resume --out "$dir"
  else
    $T train --plant "$plant" --method "$method" --seed "$seed" --frames 100000 --out "$dir"
  fi
  score=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['final_return'])" "$dir/summary.json")
  if python3 -c "import sys; sys.exit(0 if float(sys.argv[1]) >= float(sys.argv[2]) else 1)" "$score" "$bar"; then
    echo "PASS $name: $method on $plant, seed $seed: $score >= $bar"
  else
    echo "FAIL $name: $method on $plant, seed $seed: $score < $bar"
    failed=1
  fi
done
if [ $matched = 0 ]; then
  echo "unknown claim '$wanted' (known: mcc, llc)" >&2
  exit 2
fi
exit $failed
