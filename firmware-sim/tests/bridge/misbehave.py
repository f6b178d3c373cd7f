"""A stand-in for the bridge's Python that serves a one-dimensional environment
(observation = steps taken so far / 10, reward 1, truncated after 10 steps) and
misbehaves as $FAKE_MODE says:

- huge-handshake: announces a handshake of 4 GiB and sends nothing more
- bad-bounds: an action bound with low >= high
- bad-dt: dt = 0
- nan-obs: the observation is NaN from step $FAKE_AFTER (default 50) on, counted over
  the process's life
- nan-reward: the reward is NaN from step $FAKE_AFTER on
- crash: serves $FAKE_AFTER requests, then dies at the next one with a last word on
  standard error, as a child that segfaults or is killed would
- anything else: behaves
"""
import json, os, struct, sys

mode = os.environ.get("FAKE_MODE", "")
after = int(os.environ.get("FAKE_AFTER", "50"))
spec = {"obs_dim": 1, "obs_low": [-10.0], "obs_high": [10.0], "action_low": [-1.0],
        "action_high": [1.0], "max_steps": 10, "reward_threshold": None, "dt": 0.1,
        "versions": {"fake": "1"}}
if mode == "bad-bounds":
    spec["action_low"] = [1.0]
if mode == "bad-dt":
    spec["dt"] = 0.0
data = json.dumps(spec).encode()
out, inp = sys.stdout.buffer, sys.stdin.buffer
if mode == "huge-handshake":
    out.write(b"TGB1\x00" + struct.pack("<I", 0xFFFFFFFF))
    out.flush()
    inp.read(1)
    sys.exit(0)
out.write(b"TGB1\x00" + struct.pack("<I", len(data)) + data)
out.flush()
steps, total, served = {}, 0, 0
while True:
    op = inp.read(1)
    if mode == "crash" and served == after:
        sys.stderr.write("fake bridge: segmentation fault\n")
        sys.stderr.flush()
        os._exit(3)
    served += 1
    if op == b"R":
        index, _seed = struct.unpack("<IQ", inp.read(12))
        steps[index] = 0
        out.write(b"\x00" + struct.pack("<f", 0.0))
    elif op == b"S":
        (n,) = struct.unpack("<I", inp.read(4))
        reply = b"\x00"
        for _ in range(n):
            (index,) = struct.unpack("<I", inp.read(4))
            inp.read(4)
            steps[index] = steps.get(index, 0) + 1
            total += 1
            bad = total >= after
            obs = float("nan") if bad and mode == "nan-obs" else steps[index] / 10
            reward = float("nan") if bad and mode == "nan-reward" else 1.0
            reply += struct.pack("<fdB", obs, reward, 2 if steps[index] >= 10 else 0)
        out.write(reply)
    else:
        sys.exit(0)
    out.flush()
