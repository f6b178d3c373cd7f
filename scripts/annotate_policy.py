#!/usr/bin/env python3
"""Prints a policy file as a byte table (offset, bytes, field, value), following the
layout of docs/policy-format.md. Used to write that page's worked example; handy for
looking inside a file by hand. Usage: annotate_policy.py FILE"""
import struct
import sys
import zlib


class Reader:
    def __init__(self, data):
        self.data, self.pos, self.rows = data, 0, []

    def take(self, n, field, value):
        raw = self.data[self.pos:self.pos + n]
        self.rows.append((self.pos, raw.hex(" "), field, value))
        self.pos += n
        return raw

    def varint(self, field):
        start, value, shift = self.pos, 0, 0
        while True:
            b = self.data[self.pos]
            self.pos += 1
            value |= (b & 0x7F) << shift
            shift += 7
            if b < 0x80:
                break
        self.rows.append((start, self.data[start:self.pos].hex(" "), field, value))
        return value

    def f32(self, field):
        return self.take(4, field, struct.unpack("<f", self.data[self.pos:self.pos + 4])[0])

    def floats(self, field):
        n = self.varint(field + " (byte length)")
        vals = struct.unpack("<%df" % (n // 4), self.data[self.pos:self.pos + n])
        self.take(n, field, ", ".join("%g" % v for v in vals))

    def dense(self, name):
        self.floats(name + ".weight")
        self.floats(name + ".bias")

    def trunk(self, name):
        n = self.varint(name + ".trunk (layer count)")
        for i in range(n):
            self.dense("%s.trunk[%d]" % (name, i))


def main(path):
    data = open(path, "rb").read()
    r = Reader(data)
    r.take(4, "magic", data[:4].decode("ascii", "replace"))
    version = r.varint("format version")
    if version not in (1, 2, 3, 4):
        sys.exit("format version %d is not one this script reads (1 to 4)" % version)
    r.varint("payload length")
    r.varint("obs_dim")
    r.varint("act_dim")
    for i in range(r.varint("hidden (count)")):
        r.varint("hidden[%d]" % i)
    r.varint("activation (0 = ReLU, 1 = tanh)")
    if r.varint("obs_norm (0 = None, 1 = Some)"):
        r.floats("obs_norm.mean")
        r.floats("obs_norm.std")
    r.floats("action_low")
    r.floats("action_high")
    r.f32("log_std_min")
    r.f32("log_std_max")
    r.dense("actor.prev_projection")
    r.trunk("actor")
    r.dense("actor.mean")
    r.dense("actor.log_std")
    r.trunk("critic")
    r.dense("critic.output")
    if r.varint("critic2 (0 = None, 1 = Some)"):
        r.trunk("critic2")
        r.dense("critic2.output")
    r.f32("switch_alpha")
    r.take(1, "advantage_clip", bool(data[r.pos]))
    if version >= 2:
        rule = r.varint("switching (0 = critic, 1 = always act, 2 = hold, 3 = count, 4 = gate)")
        if rule == 2:
            r.take(1, "hold (ticks per decision)", data[r.pos])
        elif rule == 3:
            r.take(1, "count (hold counts the critics value)", data[r.pos])
        elif rule == 4:
            r.dense("gate (the actor's switch head)")
    crc = zlib.crc32(data[:r.pos])
    r.take(4, "crc32 (LE)", "0x%08x (computed 0x%08x)" % (struct.unpack("<I", data[r.pos:r.pos + 4])[0], crc))
    print("| offset | bytes | field | value |")
    print("|---|---|---|---|")
    for off, raw, field, value in r.rows:
        print("| %d | `%s` | %s | %s |" % (off, raw, field, value))
    if r.pos != len(data):
        print("trailing bytes:", len(data) - r.pos)


if __name__ == "__main__":
    main(sys.argv[1])
