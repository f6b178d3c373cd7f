"""A plant of a user's own, written in Python, for the bridge's `gym:module:EnvId` form.

Gymnasium's `gym.make("own_env:Integrator-v0")` imports `own_env` (which registers the
environment below) and then makes `Integrator-v0`; the module only needs to be
importable by the bridge's Python (here through PYTHONPATH).

Integrator-v0: x' = x + dt u with dt = 0.1 s; the reward -x^2 asks to drive x to zero;
observation [x] in [-10, 10], action u in [-2, 2]; 50 steps.
"""

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class Integrator(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self):
        self.observation_space = spaces.Box(-10.0, 10.0, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Box(-2.0, 2.0, shape=(1,), dtype=np.float32)
        self.dt = 0.1
        self.x = 0.0

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.x = float(self.np_random.uniform(-1.0, 1.0))
        return np.array([self.x], dtype=np.float32), {}

    def step(self, action):
        u = float(np.clip(action[0], -2.0, 2.0))
        self.x += self.dt * u
        return np.array([self.x], dtype=np.float32), -self.x * self.x, False, False, {}


gym.register(id="Integrator-v0", entry_point=Integrator, max_episode_steps=50)
