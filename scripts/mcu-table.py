#!/usr/bin/env python3
"""The microcontroller table of docs/microcontroller.md, measured from trained runs.

For each run directory: export its policy in every weight encoding (`taac-train export
--weights`, with the parity check), run each file in the loop on the host (SIL, 20
episodes from --episode-seed 1000: return, success, repeat ratio) and on the Cortex-M4F
PIL firmware built with the file's own decider capacities (one episode: instructions per
decision, mean and maximum, the share of a 20 ms period at 64 MHz, the stack's high-water
mark, and the image's sections). Prints one Markdown row per run and encoding.

    python3 scripts/mcu-table.py RUN_DIR [RUN_DIR...] > table.md

Needs taac-train and firmware-sim built (target/release), the Cortex-M toolchain of
firmware-m4/README.md, qemu-system-arm, and for `gym:` plants the bridge's venv.
"""

import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TRAIN = os.path.join(ROOT, "target/release/taac-train")
SIM = os.path.join(ROOT, "target/release/firmware-sim")
FIRMWARE = os.path.join(ROOT, "firmware-m4")
ELF = os.path.join(FIRMWARE, "target/thumbv7em-none-eabihf/release/pil")
CLOCK_HZ = 64e6
PERIOD_S = 0.02


def n(x):
    """A count with the docs' thousands separator."""
    return f"{x:,.0f}".replace(",", " ")


def run(cmd, **kw):
    out = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if out.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{out.stderr}")
    return out.stdout


def pil_build(capacities):
    """The PIL firmware built with these decider capacities; its section sizes."""
    env = dict(os.environ, TAAC_PIL_CAPACITIES=",".join(map(str, capacities)),
               RUSTC="/usr/bin/rustc", RUSTC_BOOTSTRAP="1")
    run(["/usr/bin/cargo", "build", "--release", "-Z", "build-std=core", "--features", "pil",
         "--bin", "pil"], cwd=FIRMWARE, env=env)
    sizes = {}
    for line in run(["size", "-A", ELF]).splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith("."):
            sizes[parts[0]] = int(parts[1])
    return sizes


def main(runs):
    print("| plant | hidden | weights | file bytes | mean return (20) | success | repeat ratio "
          "| instructions per decision (mean / max) | multiply-adds | share of 20 ms at 64 MHz "
          "| code flash | decision state | stack |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    work = tempfile.mkdtemp()
    for rundir in runs:
        config = json.load(open(os.path.join(rundir, "config.json")))
        plant = config["plant"]
        hidden = ", ".join(map(str, config["resolved"]["hidden"]))
        built = None
        for weights in ["f32", "f16", "int8"]:
            policy = os.path.join(work, f"{os.path.basename(rundir)}-{weights}.taac")
            run([TRAIN, "export", "--run", rundir, "--out", policy, "--weights", weights])
            info = json.loads(run([SIM, "inspect", policy, "--json"]))
            caps = info["decider_capacities"]
            capacities = (caps["obs"], caps["act"], caps["hidden"])
            if built != capacities:
                sizes = pil_build(capacities)
                built = capacities
            sil = json.loads(run([SIM, "run", "--policy", policy, "--plant", plant,
                                  "--episodes", "20", "--episode-seed", "1000", "--json"]))
            pil = json.loads(run([SIM, "run", "--policy", policy, "--plant", plant,
                                  "--episodes", "1", "--episode-seed", "1000", "--pil", ELF,
                                  "--clock-hz", str(CLOCK_HZ), "--period", str(PERIOD_S),
                                  "--json"]))
            if pil["returns"][0] != sil["returns"][0]:
                sys.exit(f"{policy}: PIL return {pil['returns'][0]} is not SIL's {sil['returns'][0]}")
            code = sizes[".vector_table"] + sizes[".text"] + sizes[".rodata"]
            print(f"| {plant} | ({hidden}) | {weights} | {n(info['bytes'])} "
                  f"| {sil['mean_return']:.2f} | {sil['success_rate']:.2f} | {sil['repeat_ratio']:.2f} "
                  f"| {n(pil['target_instructions_per_decision'])} / {n(pil['target_instructions_max'])} "
                  f"| {n(sil['multiply_adds_per_decision'])} "
                  f"| {100 * pil['period_share_mean']:.1f} % / {100 * pil['period_share_max']:.1f} % "
                  f"| {n(code)} | {n(info['decision_state_bytes'])} | {n(pil['target_stack_bytes'])} |",
                  flush=True)
    # leave the default build (the host's capacities) behind, as CI and the tests expect
    pil_build((64, 16, 1024))


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
