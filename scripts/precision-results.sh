#!/usr/bin/env bash
# The runs behind the table in docs/results.md of bf16 against f32: the same seeds and
# budgets as the f32 results already there, trained with --set precision=bf16 on AMX.
# About 45 minutes of wall time here, two runs at once. Finished runs are skipped and
# interrupted ones resumed; records are kept in docs/results/bf16-runs.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p taac-train -p firmware-sim
T=target/release/taac-train
K=scripts/keep-runs.sh
out=${1:-runs/bf16}
if [ -d docs/results/bf16-runs ]; then $K docs/results/bf16-runs "$out"; fi
$T sweep --methods taac,sac --plants Pendulum-v1 --seeds 0,1,2 --frames 20000 \
  --set lr=1e-3 --set initial_collect_steps=1000 --set precision=bf16 --out "$out" --parallel 2
$K "$out" docs/results/bf16-runs
$T sweep --methods taac --plants MountainCarContinuous-v0 --seeds 0,2 --frames 100000 \
  --set precision=bf16 --out "$out" --parallel 2
$K "$out" docs/results/bf16-runs
# through the bridge (scripts/setup-gym.sh first)
$T sweep --methods taac --plants gym:LunarLanderContinuous-v3 --seeds 0 --frames 100000 \
  --set precision=bf16 --out "$out" --parallel 1
$K "$out" docs/results/bf16-runs
