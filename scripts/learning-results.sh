#!/usr/bin/env bash
# The learning results of docs/results.md, from scratch: the runs (hours on 2 cores; each run is
# resumable, and finished runs are skipped), the report under docs/results/, and the
# main job's policy in the loop under ideal, noisy, delayed and faulty conditions.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p taac-train -p firmware-sim
T=target/release/taac-train
F=target/release/firmware-sim
K=scripts/keep-runs.sh
# finished runs kept in the repo are skipped (their records are all a sweep and a report need)
for d in results comparison; do
  if [ -d docs/$d/runs ]; then $K docs/$d/runs runs/$d; fi
done
$T sweep --methods taac,sac --plants MountainCarContinuous-v0 --seeds 0,1,2 \
  --frames 100000 --out runs/results
$T sweep --methods taac,sac --plants Pendulum-v1 --seeds 0,1,2 --frames 20000 \
  --set lr=1e-3 --set initial_collect_steps=1000 --out runs/results
# the real SimpleControl tasks through the bridge (needs scripts/setup-gym.sh)
$T sweep --methods taac,sac --plants gym:LunarLanderContinuous-v3,gym:InvertedDoublePendulum-v5 \
  --seeds 0,1,2 --frames 100000 --out runs/results
$K runs/results docs/results/runs
$T report runs/results --out docs/results
# the paper's eight methods on its three SimpleControl tasks, f32 (many hours
# here; finished runs' records are in docs/comparison/runs)
$T sweep --methods taac,taac-1td,taac-ntd,sac-nrep,sac-krep,sac-ez,sac-hybrid,sac \
  --plants MountainCarContinuous-v0,gym:LunarLanderContinuous-v3,gym:InvertedDoublePendulum-v5 \
  --seeds 0,1,2 --frames 100000 --set precision=f32 --out runs/comparison --parallel 1
$K runs/comparison docs/comparison/runs
$T report runs/comparison --out docs/comparison
mcc=MountainCarContinuous-v0
# the main job's policy: TAAC seed 0 (a kept record has no policy file; the run is
# deterministic per seed, so training it again gives the same file)
policy=runs/mcc-taac-0/policy.taac
if [ ! -f "$policy" ]; then
  if [ -f runs/mcc-taac-0/checkpoint.bin ] || [ -f runs/mcc-taac-0/checkpoint.json ]; then
    $T train --resume --out runs/mcc-taac-0
  else
    $T train --plant $mcc --method taac --seed 0 --frames 100000 --out runs/mcc-taac-0
  fi
fi
run() { echo "## firmware-sim run $*"; $F run --policy "$policy" --plant $mcc --episodes 10 "$@"; }
run --trace docs/results/trace-ideal
run --sensor-noise 0.005 --act-delay 1
run --sensor-bits 12 --sensor-range 2 --act-delay 2 --act-rate 0.2
run --fault nan:20:30 --fault dropout:40:60 --fault stuck:70:80 --fault authority:0:50:0.5
scripts/callgrind.sh "$policy"
