#!/usr/bin/env python3
"""Records golden trajectories from the reference Python packages, for the Rust plant
tests (which need no Python). Each episode stores the initial physical state after
reset, the actions sent, and what the reference returned: observations, rewards,
terminated and truncated flags, and the physical state after every step.

Run once, in a throwaway venv, from the repository root:

    python3 -m venv /tmp/gymvenv
    /tmp/gymvenv/bin/pip install "gymnasium[mujoco]==1.4.0" dm-control==1.0.52
    /tmp/gymvenv/bin/python firmware-sim/golden/record.py firmware-sim/tests/data

Recorded with gymnasium 1.4.0, numpy 2.4.6, mujoco 4.0.1, dm-control 1.0.52.
"""
import json
import os
import sys

import numpy as np

OUT = sys.argv[1] if len(sys.argv) > 1 else "firmware-sim/tests/data"


def floats(a):
    """Exact: repr of a Python float round-trips, and f32 -> f64 is exact."""
    return [float(v) for v in np.asarray(a, dtype=np.float64).ravel()]


def save(name, episodes, note):
    path = os.path.join(OUT, name + ".json")
    with open(path, "w") as f:
        json.dump({"plant": name, "note": note, "episodes": episodes}, f, separators=(",", ":"))
    print("wrote", path, sum(len(e["actions"]) for e in episodes), "steps")


def gym_episodes(env_id, seeds, policy, state_of, max_steps=None):
    import gymnasium as gym

    env = gym.make(env_id)
    episodes = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(1000 + seed)
        ep = {"seed": seed, "init": floats(state_of(env.unwrapped)), "reset_obs": floats(obs),
              "actions": [], "obs": [], "rewards": [], "terminated": [], "truncated": [], "state": []}
        t = 0
        while True:
            a = np.asarray(policy(seed, obs, rng), dtype=np.float32).reshape(env.action_space.shape)
            obs, r, term, trunc, _ = env.step(a)
            ep["actions"].append(floats(a))
            ep["obs"].append(floats(obs))
            ep["rewards"].append(float(r))
            ep["terminated"].append(bool(term))
            ep["truncated"].append(bool(trunc))
            ep["state"].append(floats(state_of(env.unwrapped)))
            t += 1
            if term or trunc or (max_steps and t >= max_steps):
                break
        episodes.append(ep)
    return episodes


def mcc_policy(seed, obs, rng):
    if seed == 4:  # pump energy: reaches the goal, so termination and +100 are covered
        return [1.0 if obs[1] >= 0 else -1.0]
    return [rng.uniform(-1.5, 1.5)]  # includes actions the plant must clip


def mujoco_state(u):
    return np.concatenate([u.data.qpos, u.data.qvel, u.data.qfrc_constraint[:1]])


def ip_policy(seed, obs, rng):
    # a noisy stabilising PD law keeps episodes long enough to be interesting
    x, th, xd, thd = obs
    return [np.clip(1.0 * x + 10.0 * th + 0.8 * xd + 1.0 * thd + rng.normal(0, 0.3 + 0.3 * seed), -3, 3)]


def idp_policy(seed, obs, rng):
    return [rng.uniform(-1, 1) * (0.2 + 0.2 * seed)]


def rail_episode(env_id, push, steps):
    """Steps the unwrapped env past termination, pushing the cart into the slider limit,
    so that the soft joint limit is exercised (Gymnasium itself would stop earlier)."""
    import gymnasium as gym

    env = gym.make(env_id)
    obs, _ = env.reset(seed=99)
    u = env.unwrapped
    ep = {"seed": 99, "init": floats(mujoco_state(u)), "reset_obs": floats(obs),
          "actions": [], "obs": [], "rewards": [], "terminated": [], "truncated": [], "state": []}
    for t in range(steps):
        a = np.asarray([push if t < steps // 2 else -push], dtype=np.float32)
        obs, r, term, trunc, _ = u.step(a)
        ep["actions"].append(floats(a))
        ep["obs"].append(floats(obs))
        ep["rewards"].append(float(r))
        ep["terminated"].append(bool(term))
        ep["truncated"].append(False)
        ep["state"].append(floats(mujoco_state(u)))
    return ep


def dm_cartpole(task, seeds, amplitude):
    from dm_control import suite

    episodes = []
    for seed in seeds:
        env = suite.load("cartpole", task, task_kwargs={"random": seed})
        ts = env.reset()
        ph = env.physics
        rng = np.random.default_rng(2000 + seed)
        ep = {"seed": seed, "init": floats(np.concatenate([ph.data.qpos, ph.data.qvel])),
              "reset_obs": floats(np.concatenate([ts.observation["position"], ts.observation["velocity"]])),
              "actions": [], "obs": [], "rewards": [], "terminated": [], "truncated": [], "state": []}
        phase = rng.uniform(0, 6.3)
        t = 0
        while not ts.last():
            a = np.clip(amplitude[seed % len(amplitude)] * np.sin(0.02 * t + phase) + rng.normal(0, 0.3), -1.2, 1.2)
            a = float(np.float32(a))  # the plants take f32 actions, as the policies emit
            ts = env.step([a])
            ep["actions"].append([float(a)])
            ep["obs"].append(floats(np.concatenate([ts.observation["position"], ts.observation["velocity"]])))
            ep["rewards"].append(float(ts.reward))
            ep["terminated"].append(False)
            ep["truncated"].append(bool(ts.last()))
            ep["state"].append(floats(np.concatenate([ph.data.qpos, ph.data.qvel])))
            t += 1
        episodes.append(ep)
    return episodes


def main():
    os.makedirs(OUT, exist_ok=True)
    save("MountainCarContinuous-v0",
         gym_episodes("MountainCarContinuous-v0", range(5), mcc_policy, lambda u: np.asarray(u.state, dtype=np.float64)),
         "state = [position, velocity]; seeds 0-3 random actions in +-1.5, seed 4 pumps energy to the goal")
    save("Pendulum-v1",
         gym_episodes("Pendulum-v1", range(5), lambda s, o, rng: [rng.uniform(-2.5, 2.5)], lambda u: np.asarray(u.state, dtype=np.float64)),
         "state = [theta, theta_dot]; random torques in +-2.5 (clipped to +-2)")
    save("InvertedPendulum-v5",
         gym_episodes("InvertedPendulum-v5", range(4), ip_policy, mujoco_state, max_steps=300)
         + [rail_episode("InvertedPendulum-v5", 1.0, 60)],
         "state = [qpos, qvel, qfrc_constraint[0]]; noisy PD control, cut at 300 steps; "
         "the last episode pushes into the slider limit past termination")
    save("InvertedDoublePendulum-v5",
         gym_episodes("InvertedDoublePendulum-v5", range(6), idp_policy, mujoco_state)
         + [rail_episode("InvertedDoublePendulum-v5", 0.5, 60)],
         "state = [qpos, qvel, qfrc_constraint[0]]; random actions, episodes end when the tip falls; "
         "the last episode pushes into the slider limit past termination")
    save("cartpole-swingup", dm_cartpole("swingup", range(3), [0.3, 0.6, 1.2]),
         "state = [qpos, qvel]; smooth noisy pushes; seed 2 drives the cart into the rail limit")
    save("cartpole-balance", dm_cartpole("balance", range(2), [0.1, 0.4]),
         "state = [qpos, qvel]; smooth noisy pushes")


if __name__ == "__main__":
    main()
