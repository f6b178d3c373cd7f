"""How often TAAC's initial collection on MountainCarContinuous-v0 never reaches the flag.

The collection (docs/algorithm.md section 4) draws a_hat ~ U[-1, 1] and b ~ U{0, 1} every frame and
repeats the previous action when b = 0. This simulates blocks of 10 000 frames (the
simple-control preset's initial_collect_steps) with Gymnasium's own plant and prints the
share of blocks without a single flag and the per-episode flag rate.

    .venv-gym/bin/python scripts/mcc_warmup_odds.py [BLOCKS]
"""

import sys

import gymnasium as gym
import numpy as np


def main() -> None:
    blocks = int(sys.argv[1]) if len(sys.argv) > 1 else 400
    env = gym.make("MountainCarContinuous-v0")
    rng = np.random.default_rng(12345)
    without, hits, episodes = 0, 0, 0
    for _ in range(blocks):
        frames, hit = 0, False
        while frames < 10_000:
            env.reset(seed=int(rng.integers(1 << 31)))
            prev = np.zeros(1, dtype=np.float32)
            done = False
            while not done and frames < 10_000:
                proposal = rng.uniform(-1, 1, 1).astype(np.float32)
                action = proposal if rng.integers(2) == 1 else prev
                _, _, terminated, truncated, _ = env.step(action)
                prev, frames = action, frames + 1
                done = terminated or truncated
            if done:
                episodes += 1
                if terminated:
                    hits, hit = hits + 1, True
        without += not hit
    print(
        f"{blocks} collections of 10 000 frames: {without / blocks:.3f} without a flag; "
        f"flag in {hits / episodes:.3f} of {episodes} episodes"
    )


if __name__ == "__main__":
    main()
