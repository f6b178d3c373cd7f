"""The Gymnasium side of firmware-sim's bridge: hosts Gymnasium environments in this
process and serves resets and steps over stdin/stdout in a compact binary protocol.

Started by the Rust side (firmware_sim::bridge) as

    python -u gym_bridge.py ENV_ID NUM_ENVS

Everything is little-endian. On start the child writes a handshake,
    b"TGB1", status u8, length u32, then `length` bytes:
    status 0: a JSON object describing the environment; status 1: an error message.
Then it serves requests until stdin closes or it reads b"Q":
    b"R" index u32, seed u64                   -> status 0, obs f32 * obs_dim
    b"S" count u32, then count times:          -> status 0, then count times:
         index u32, action f32 * act_dim             obs f32 * obs_dim, reward f64, flags u8
                                                     (bit 0 terminated, bit 1 truncated)
Any failure replies status 1, length u32 and a UTF-8 message, and the child goes on
serving (the Rust side decides what to do). Nothing but protocol bytes goes to stdout:
Python's own stdout is redirected to stderr before any package is imported.
"""

import json
import struct
import sys

OUT = sys.stdout.buffer
sys.stdout = sys.stderr  # a stray print must not corrupt the protocol
IN = sys.stdin.buffer


def send(status, payload):
    OUT.write(status.to_bytes(1, "little") + payload)
    OUT.flush()


def send_error(message):
    data = message.encode("utf-8", "replace")
    send(1, struct.pack("<I", len(data)) + data)


def read_exact(n):
    data = IN.read(n)
    if data is None or len(data) < n:
        raise EOFError
    return data


def describe(env):
    import numpy as np

    obs_space, act_space = env.observation_space, env.action_space
    if len(obs_space.shape) != 1:
        raise ValueError(f"observations of shape {obs_space.shape} are not a flat vector")
    if not hasattr(act_space, "low") or len(act_space.shape) != 1:
        raise ValueError(f"the action space {act_space} is not a continuous box")
    u = env.unwrapped
    dt = getattr(u, "dt", None)
    if dt is None:
        fps = env.metadata.get("render_fps") or getattr(u, "metadata", {}).get("render_fps")
        dt = 1.0 / fps if fps else 1.0
    finite = lambda xs: [float(x) if np.isfinite(x) else (1e30 if x > 0 else -1e30) for x in xs]
    spec = env.spec
    return {
        "obs_dim": int(obs_space.shape[0]),
        "obs_low": finite(obs_space.low),
        "obs_high": finite(obs_space.high),
        "action_low": [float(x) for x in act_space.low],
        "action_high": [float(x) for x in act_space.high],
        "max_steps": int(spec.max_episode_steps) if spec and spec.max_episode_steps else 1000,
        "reward_threshold": spec.reward_threshold if spec else None,
        "dt": float(dt),
        "versions": versions(),
    }


def versions():
    out = {"python": sys.version.split()[0]}
    for name in ("gymnasium", "numpy", "mujoco", "Box2D"):
        try:
            out[name] = __import__(name).__version__
        except Exception:
            pass
    return out


def main():
    if len(sys.argv) != 3:
        OUT.write(b"TGB1")
        send_error("usage: gym_bridge.py ENV_ID NUM_ENVS")
        return 2
    env_id, count = sys.argv[1], int(sys.argv[2])
    OUT.write(b"TGB1")
    try:
        import numpy as np
        import gymnasium as gym
    except ModuleNotFoundError as e:
        send_error(
            f"{sys.executable} cannot import {e.name} "
            "(run scripts/setup-gym.sh, or point TAAC_GYM_PYTHON at a Python with gymnasium)"
        )
        return 1
    try:
        envs = [gym.make(env_id) for _ in range(count)]
        info = describe(envs[0])
    except Exception as e:  # report it to the parent rather than die silently
        send_error(f"{type(e).__name__}: {e}")
        return 1
    data = json.dumps(info).encode()
    send(0, struct.pack("<I", len(data)) + data)
    obs_dim, act_dim = info["obs_dim"], len(info["action_low"])
    obs_fmt = f"<{obs_dim}f"
    act_size = 4 * act_dim
    while True:
        try:
            op = IN.read(1)
        except Exception:
            return 0
        if not op or op == b"Q":
            return 0
        try:
            if op == b"R":
                index, seed = struct.unpack("<IQ", read_exact(12))
                obs, _ = envs[index].reset(seed=seed)
                send(0, struct.pack(obs_fmt, *np.asarray(obs, dtype=np.float32)))
            elif op == b"S":
                (n,) = struct.unpack("<I", read_exact(4))
                requests = []
                for _ in range(n):
                    (index,) = struct.unpack("<I", read_exact(4))
                    action = np.frombuffer(read_exact(act_size), dtype="<f4")
                    requests.append((index, action))
                parts = []
                for index, action in requests:
                    obs, reward, terminated, truncated, _ = envs[index].step(action)
                    flags = (1 if terminated else 0) | (2 if truncated else 0)
                    parts.append(struct.pack(obs_fmt, *np.asarray(obs, dtype=np.float32)))
                    parts.append(struct.pack("<dB", float(reward), flags))
                send(0, b"".join(parts))
            else:
                send_error(f"unknown request {op!r}")
                return 1
        except EOFError:
            return 0
        except Exception as e:
            send_error(f"{type(e).__name__}: {e}")


if __name__ == "__main__":
    sys.exit(main())
