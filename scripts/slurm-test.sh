#!/usr/bin/env bash
# `taac-train sweep --slurm` for real, on a single-node Slurm started here
# (scripts/slurm-local.sh): an array of four short runs completes (the job-completion
# log says so), a task killed mid-run resumes from its checkpoint when the script is
# submitted again, and `report` over the Slurm sweep's directory matches a local
# sweep's of the same plan (returns, n-scores, repeat ratios; wall times aside).
#
#   scripts/slurm-test.sh [WORKDIR]     (.ci/run calls it; about a minute)
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-$(mktemp -d)}
mkdir -p "$work"
work=$(cd "$work" && pwd)
cargo build --release -q -p taac-train
T=${CARGO_TARGET_DIR:-$PWD/target}/release/taac-train

trap 'scripts/slurm-local.sh stop "$work/slurm"' EXIT
eval "export $(scripts/slurm-local.sh start "$work/slurm" | grep '^SLURM_CONF=')"
jobcomp=$work/slurm/log/jobcomp.txt

# Short runs: small networks, a checkpoint every 500 frames.
small=(--plants Pendulum-v1 --set hidden=32,32 --set initial_collect_steps=500
  --set eval_interval=500 --set eval_episodes=2)

# 1. four runs as four array tasks
"$T" sweep --methods taac,sac --seeds 0,1 --frames 1500 "${small[@]}" \
  --out "$work/slurm-runs" --slurm "$work/slurm-runs"
job=$(sbatch --parsable --wait "$work/slurm-runs/sweep.sbatch")
done_tasks=$(grep -c "JobState=COMPLETED .*ArrayJobId=$job " "$jobcomp" || true)
if [ "$done_tasks" != 4 ]; then
  echo "FAIL: $done_tasks of 4 array tasks of job $job completed:" >&2
  cat "$jobcomp" "$work/slurm-runs/logs/"slurm-* >&2
  exit 1
fi
echo "the array job $job: 4 of 4 tasks completed (jobcomp)"

# 2. a task killed after its first checkpoint resumes when the script is submitted again
"$T" sweep --methods taac --seeds 5 --frames 4000 "${small[@]}" \
  --out "$work/slurm-runs" --slurm "$work/kill"
job=$(sbatch --parsable "$work/kill/sweep.sbatch")
run=$work/slurm-runs/Pendulum-v1/taac-s5
for _ in $(seq 1 600); do
  [ -f "$run/checkpoint.bin" ] && break
  sleep 0.1
done
scancel --signal=KILL "$job"
for _ in $(seq 1 100); do
  squeue -h -j "$job" 2>/dev/null | grep -q . || break
  sleep 0.2
done
if [ -f "$run/summary.json" ]; then
  echo "FAIL: the run finished before it could be killed; lengthen it" >&2
  exit 1
fi
sbatch --parsable --wait "$work/kill/sweep.sbatch" >/dev/null
grep -q "resuming" "$work/slurm-runs/logs/Pendulum-v1-taac-s5.log" || {
  echo "FAIL: the resubmitted task did not resume:" >&2
  cat "$work/slurm-runs/logs/Pendulum-v1-taac-s5.log" >&2
  exit 1
}
[ -f "$run/summary.json" ] || { echo "FAIL: the resumed run did not finish" >&2; exit 1; }
frame=$(grep -o 'at frame [0-9]*' "$work/slurm-runs/logs/Pendulum-v1-taac-s5.log" | grep -o '[0-9]*$')
echo "the task killed mid-run resumed at frame $frame from its checkpoint and finished"

# 3. the same plans run here, without Slurm, report the same
"$T" sweep --methods taac,sac --seeds 0,1 --frames 1500 "${small[@]}" \
  --out "$work/local-runs" --parallel 1 >/dev/null
"$T" sweep --methods taac --seeds 5 --frames 4000 "${small[@]}" \
  --out "$work/local-runs" --parallel 1 >/dev/null
strip='import json, sys
report = json.load(sys.stdin)
rows = report["lines"]
for r in rows:
    r.pop("frames_per_second", None)
# and the plan files of both directories count the same runs, all finished
sweeps = [(s["runs"], s["finished"]) for s in report["sweeps"]]
print(json.dumps([rows, sweeps], sort_keys=True))'
a=$("$T" report "$work/slurm-runs" --out "$work/report-slurm" --json | python3 -c "$strip")
b=$("$T" report "$work/local-runs" --out "$work/report-local" --json | python3 -c "$strip")
if [ "$a" != "$b" ]; then
  echo "FAIL: the Slurm sweep's report differs from the local sweep's" >&2
  echo "slurm: $a" >&2
  echo "local: $b" >&2
  exit 1
fi
echo "report over the Slurm sweep's directory matches the local sweep's"
# the killed and resumed run has the uninterrupted run's rows up to its checkpoint and
# the same frames after it (not the same values: a resume starts a new episode where the
# checkpoint was taken, as `train --resume` documents)
python3 - "$run/metrics.csv" "$work/local-runs/Pendulum-v1/taac-s5/metrics.csv" "$frame" <<'PY'
import csv, sys
clock = {"seconds", "updates_per_second"}
def rows(path):
    with open(path) as f:
        return [{k: v for k, v in r.items() if k not in clock} for r in csv.DictReader(f)]
a, b, at = rows(sys.argv[1]), rows(sys.argv[2]), int(sys.argv[3])
if [r["frame"] for r in a] != [r["frame"] for r in b]:
    sys.exit(f"FAIL: the resumed run's frames differ: {[r['frame'] for r in a]}")
before = [r for r in a if int(r["frame"]) <= at]
if before != [r for r in b if int(r["frame"]) <= at]:
    sys.exit("FAIL: the resumed run's rows up to its checkpoint differ from the uninterrupted run's")
print(f"the resumed run: {len(before)} rows up to its checkpoint as the uninterrupted run's, the same {len(a)} frames in all")
PY
