#!/usr/bin/env bash
# Copies every finished run's record (config.json, metrics.csv, summary.json: a few KB)
# from one tree of runs to another, keeping the PLANT/METHOD-sSEED layout, and skips runs
# the destination already holds finished. Checkpoints (megabytes each) and policy files
# stay behind. The sweep's plan file (sweep.json: what the sweep was asked to run, which
# `report` counts its progress against) goes along; where both trees have one, the
# destination's gets the plans it lacks (a plan of the same runs listed in another order
# is not lacking).
#
# Why: run directories live in the ignored runs/ and die with the machine; the records
# are all `taac-train report` reads, and a sweep skips a run whose summary.json covers
# its budget. So the records are committed under docs/, and copied back before a sweep
# continues on a fresh machine:
#
#   scripts/keep-runs.sh runs/comparison docs/comparison/runs   # keep what finished
#   scripts/keep-runs.sh docs/comparison/runs runs/comparison   # fresh machine: skip it
#
# --unfinished also keeps each run that has a checkpoint and no summary yet: its
# config.json, its metrics.csv and its checkpoint, compressed (checkpoint.bin.zst, zstd
# with a long window, which finds the replay's next observations repeating its
# observations: about half the checkpoint's size). Copying such a record back
# unpacks the checkpoint, so that the sweep resumes the run where it was kept rather
# than from frame 0: for a run longer than a machine lives. The compressed checkpoint of
# a long run is tens of megabytes; once the run finishes, keeping it again replaces the
# compressed checkpoint with the finished record.
#
#   scripts/keep-runs.sh --unfinished runs/hopper docs/comparison/hopper
#   scripts/keep-runs.sh docs/comparison/hopper runs/hopper     # unpacks; sweep resumes
set -euo pipefail
unfinished=false
if [ "${1:-}" = --unfinished ]; then
  unfinished=true
  shift
fi
if [ $# -ne 2 ] || [ ! -d "$1" ]; then
  echo "usage: scripts/keep-runs.sh [--unfinished] FROM TO (FROM: a directory of runs)" >&2
  exit 2
fi
need_zstd() {
  if ! command -v zstd >/dev/null; then
    echo "keep-runs.sh: $1 needs zstd (Debian: apt-get install zstd)" >&2
    exit 1
  fi
}
from=${1%/} # without a trailing slash, so that each run's path below it strips cleanly
to=$2
kept=0
while IFS= read -r summary; do
  run=$(dirname "$summary")
  rel=${run#"$from"/}
  [ -f "$to/$rel/summary.json" ] && continue
  mkdir -p "$to/$rel"
  cp "$run/config.json" "$run/metrics.csv" "$run/summary.json" "$to/$rel/"
  rm -f "$to/$rel/checkpoint.bin.zst" # kept while unfinished; the record supersedes it
  echo "kept $rel"
  kept=$((kept + 1))
done < <(find "$from" -name summary.json -not -path '*/logs/*' | sort)
carried=0
# finished FILE: whether the run of FILE (a file in a run's directory under $from) has
# finished on either side; sets $dest, that run's directory under $to
finished() {
  local run
  run=$(dirname "$1")
  dest=$to/${run#"$from"/}
  [ -f "$run/summary.json" ] || [ -f "$dest/summary.json" ]
}
# carry FILE NAME ZSTD_ARGS...: FILE, the checkpoint (packed or not) of an unfinished run,
# goes to $dest as NAME through `zstd ZSTD_ARGS`, with the run's config and metrics. The
# checkpoint goes before the metrics: the trainer writes the metrics first, so a row the
# metrics gain meanwhile lies past the checkpoint, and the resume drops it.
carry() {
  local file=$1 name=$2 run
  shift 2
  run=$(dirname "$file")
  need_zstd "carrying $file"
  mkdir -p "$dest"
  zstd -q -f --long=27 "$@" "$file" -o "$dest/$name.tmp"
  cp "$run/config.json" "$run/metrics.csv" "$dest/"
  mv "$dest/$name.tmp" "$dest/$name"
  carried=$((carried + 1))
}
# an unfinished run kept here: its checkpoint goes back, unpacked, unless the destination
# has one of that run already (its own, which is never older)
while IFS= read -r packed; do
  finished "$packed" || [ -f "$dest/checkpoint.bin" ] && continue
  carry "$packed" checkpoint.bin -d
  echo "unpacked ${dest#"$to"/} (unfinished; its sweep resumes it)"
done < <(find "$from" -name checkpoint.bin.zst -not -path '*/logs/*' | sort)
if $unfinished; then
  while IFS= read -r checkpoint; do
    finished "$checkpoint" && continue
    carry "$checkpoint" checkpoint.bin.zst -19 -T0
    echo "kept ${dest#"$to"/} unfinished, with its checkpoint ($(du -h "$dest/checkpoint.bin.zst" | cut -f1))"
  done < <(find "$from" -name checkpoint.bin -not -path '*/logs/*' | sort)
fi
if [ -f "$from/sweep.json" ]; then
  mkdir -p "$to"
  if [ ! -f "$to/sweep.json" ]; then
    cp "$from/sweep.json" "$to/sweep.json"
    echo "kept sweep.json"
  elif ! cmp -s "$from/sweep.json" "$to/sweep.json"; then
    python3 - "$from/sweep.json" "$to/sweep.json" <<'PY'
import json, os, sys
src, dst = (json.load(open(p)) for p in sys.argv[1:3])
for path, f in zip(sys.argv[1:3], (src, dst)):
    if f.get("schema") != "taac.sweep/1":
        sys.exit(f"keep-runs.sh: {path} is not a sweep plan file of schema taac.sweep/1")
# plans that name the same runs are the same plan (taac-train's Plan::names_same_runs):
# methods, plants and seeds in any order; budget, preset and overrides (in order) equal
def runs(p):
    return (frozenset(p["methods"]), frozenset(p["plants"]), frozenset(p["seeds"]),
            p["frames"], p["preset"], tuple(p["overrides"]))
have = {runs(p) for p in dst["plans"]}
new = []
for p in src["plans"]:
    if runs(p) not in have:
        have.add(runs(p))
        new.append(p)
if new:
    dst["plans"] += new
    tmp = sys.argv[2] + ".tmp"
    with open(tmp, "w") as out:
        out.write(json.dumps(dst, indent=2) + "\n")
    os.replace(tmp, sys.argv[2])
    print(f"added {len(new)} plan(s) to {sys.argv[2]}")
PY
  fi
fi
echo "$kept finished run(s) copied from $from to $to"
if [ "$carried" -gt 0 ]; then
  echo "$carried unfinished run(s) carried with their checkpoints"
fi
