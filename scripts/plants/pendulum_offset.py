"""Pendulum-v1 with every reward raised by a constant, for the bridge's `gym:MODULE:ID` form.

`PendulumPositive-v1` is Gymnasium's Pendulum-v1 (same dynamics, starts, 200-step time
limit) whose reward is `-cost + 16.2736044`, where 16.2736044 = pi^2 + 0.1 * 8^2 +
0.001 * 2^2 is the largest cost a step can have: every reward is in [0, 16.27] instead
of [-16.27, 0]. Pendulum never terminates and its time limit is a truncation, which the
trainer bootstraps through, so a constant added to every reward adds the same constant
/ (1 - gamma) to every value and leaves the best policy unchanged. What it changes is
the sign of the per-step reward, the one thing docs/comparison/README.md ("SAC-Krep's
repeat ratio and the reward normaliser") tests with it. An evaluation's return is the
original one plus 200 * 16.2736044 = 3 254.72088.

`PendulumUp1-v1`, `PendulumUp2-v1`, `PendulumUp4-v1` and `PendulumUp8-v1` raise every
reward by 1, 2, 4 and 8 (rewards in [-15.27, 1] ... [-8.27, 8]): the steps between the
two signs, where a policy that keeps the pendulum up earns more than it pays.

    PYTHONPATH=scripts/plants taac-train train --plant gym:pendulum_offset:PendulumPositive-v1 ...
"""

import gymnasium as gym
from gymnasium.envs.classic_control.pendulum import PendulumEnv

# pi^2 + 0.1 * max_speed^2 + 0.001 * max_torque^2: the largest cost of one step
LARGEST_COST = 16.2736044


class PendulumOffset(PendulumEnv):
    """Pendulum-v1 whose every reward is raised by `offset`."""

    def __init__(self, offset, **kwargs):
        super().__init__(**kwargs)
        self.offset = float(offset)

    def step(self, u):
        obs, reward, terminated, truncated, info = super().step(u)
        return obs, float(reward) + self.offset, terminated, truncated, info


for name, offset in [
    ("PendulumPositive-v1", LARGEST_COST),
    ("PendulumUp1-v1", 1.0),
    ("PendulumUp2-v1", 2.0),
    ("PendulumUp4-v1", 4.0),
    ("PendulumUp8-v1", 8.0),
]:
    gym.register(
        id=name,
        entry_point=PendulumOffset,
        max_episode_steps=200,
        kwargs={"offset": offset},
    )
