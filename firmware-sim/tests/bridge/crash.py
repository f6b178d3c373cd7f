"""A stand-in for the bridge's Python: it describes a one-dimensional environment
(observation always 0, reward 0, truncated after 10 steps), serves
$FAKE_CRASH_AFTER requests (default 0) and then dies, as a child that segfaults or is
killed would."""
import json, os, struct, sys

spec = {"obs_dim": 1, "obs_low": [-1.0], "obs_high": [1.0], "action_low": [-1.0],
        "action_high": [1.0], "max_steps": 10, "reward_threshold": None, "dt": 0.1,
        "versions": {}}
data = json.dumps(spec).encode()
out, inp = sys.stdout.buffer, sys.stdin.buffer
out.write(b"TGB1\x00" + struct.pack("<I", len(data)) + data)
out.flush()
steps = {}
for _ in range(int(os.environ.get("FAKE_CRASH_AFTER", "0"))):
    op = inp.read(1)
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
            reply += struct.pack("<fdB", 0.0, 0.0, 2 if steps[index] >= 10 else 0)
        out.write(reply)
    else:
        sys.exit(0)
    out.flush()
inp.read(1)
sys.stderr.write("fake bridge: segmentation fault\n")
sys.stderr.flush()
os._exit(3)
