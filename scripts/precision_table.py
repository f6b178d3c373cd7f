#!/usr/bin/env python3
"""The README's bf16 learning table: for every finished run under ROOT, the trainer's
final greedy evaluation (summary.json), then its exported f32 file in the loop
(`firmware-sim run`, 10 episodes from seed 1000) beside the trainer's own evaluation
of the same episodes (`taac-train eval --episode-seed 1000`): returns and repeat ratios.

usage: scripts/precision_table.py ROOT [--taac-train BIN] [--firmware-sim BIN]
"""
import argparse
import json
import pathlib
import subprocess
import sys


def run_json(cmd):
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed: {out.stderr.strip()}")
    return json.loads(out.stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=pathlib.Path)
    ap.add_argument("--taac-train", default="target/release/taac-train")
    ap.add_argument("--firmware-sim", default="target/release/firmware-sim")
    args = ap.parse_args()
    print("| plant | method | seed | backend | final greedy (train) | repeat | in the loop, f32 file | repeat | trainer, same episodes | repeat | wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for summary in sorted(args.root.glob("**/summary.json")):
        run = summary.parent
        config = json.loads((run / "config.json").read_text())
        s = json.loads(summary.read_text())
        policy = run / "policy.taac"
        if policy.exists():
            loop = run_json([args.firmware_sim, "run", "--policy", str(policy), "--plant",
                             config["plant"], "--episodes", "10", "--episode-seed", "1000", "--json"])
            ours = run_json([args.taac_train, "eval", "--run", str(run), "--episodes", "10",
                             "--episode-seed", "1000", "--json"])
            cells = (f"{loop['mean_return']:.2f} | {loop['repeat_ratio']:.3f} | "
                     f"{ours['mean_return']:.2f} | {ours['repeat_ratio']:.3f}")
        else:
            cells = "(no file) | | | "
        print(f"| {config['plant']} | {config['method']} | {config['seed']} | "
              f"{s.get('backend', 'f32-faer')} | {s['final_return']:.2f} | "
              f"{s['repeat_ratio']:.3f} | {cells} | {s['seconds']:.0f} |")


if __name__ == "__main__":
    main()
