#!/usr/bin/env python3
"""Corrupted .brdfz archives for fuzzing a reader, made deterministically from valid ones.

Four kinds of mutants of each seed file:

- ``flip``: one to three bits flipped anywhere (check values included);
- ``cut``: the file truncated;
- ``splice``: the start of one seed file followed by the end of another;
- ``field``: one to four bytes overwritten outside the check fields, then every check value
  recomputed (at the seed's check offsets), so that the reader gets past the CRC to the
  structure, frames, metadata and weights behind it.

A reader must reject every ``flip``, ``cut`` and ``splice`` mutant that differs from every seed
(each changes bytes covered by a CRC-32, or the length); ``field`` mutants may be valid.

    python brdfz/native/fuzz/mutate.py --out DIR [--per-seed 200] [--seed 0] SEED.brdfz ...
    make -C brdfz/native fuzz BUILD=/tmp/b && ls DIR/*.brdfz > list && /tmp/b/fuzz_files list
"""

from __future__ import annotations

import argparse
import os
import random
import struct
import zlib

INTERESTING = (0x00, 0x01, 0x02, 0x03, 0x04, 0x05, 0x7F, 0x80, 0x81, 0xFE, 0xFF)


def _varint(data: bytes, pos: int) -> tuple[int, int]:
    value = 0
    for i in range(4):
        b = data[pos + i]
        value |= (b & 0x7F) << (7 * i)
        if not b & 0x80:
            return value, pos + i + 1
    raise ValueError("bad varint")


def check_offsets(data: bytes) -> list[int]:
    """Offsets of the 4-byte check fields of a valid archive (Header_Check, each Entry_Check)."""
    if data[8] == 1:
        out, pos = [16], 20
        for _ in range(struct.unpack_from("<I", data, 12)[0]):
            nlen, mlen, blen = data[pos + 2], *struct.unpack_from("<II", data, pos + 3)
            end = pos + 11 + nlen + mlen + blen
            out.append(end)
            pos = end + 4
        return out
    count, p = _varint(data, 11)
    models, p = _varint(data, p)
    mlen, p = _varint(data, p)
    for _ in range(models):
        p += 17 + data[p + 16]
    out = [p + mlen]
    pos = p + mlen + 4
    for _ in range(count):
        nlen, q = _varint(data, pos + 2)
        clen, q = _varint(data, q)
        blen, q = _varint(data, q)
        end = q + nlen + clen + blen
        out.append(end)
        pos = end + 4
    return out


def rechain(data: bytearray, checks: list[int]) -> None:
    """Recompute the running CRC-32 of spec section 6 into the check fields at ``checks``."""
    crc, start = 0, 0
    for off in checks:
        if off + 4 > len(data):
            return
        crc = zlib.crc32(data[start:off], crc)
        data[off:off + 4] = struct.pack("<I", crc)
        start = off + 4


def mutants(seeds: dict[str, bytes], per_seed: int, seed: int = 0):
    """Yield (name, kind, bytes); ``per_seed`` mutants of each seed file, in fixed proportions."""
    rng = random.Random(seed)
    names = sorted(seeds)
    for name in names:
        data = seeds[name]
        checks = check_offsets(data)
        in_check = {o + k for o in checks for k in range(4)}
        covered = [i for i in range(len(data)) if i not in in_check]
        for n in range(per_seed):
            kind = ("flip", "flip", "cut", "splice", "field", "field", "field", "field")[n % 8]
            out = bytearray(data)
            if kind == "flip":
                for _ in range(rng.randint(1, 3)):
                    i = rng.randrange(len(out))
                    out[i] ^= 1 << rng.randrange(8)
            elif kind == "cut":
                out = out[:rng.randrange(len(out))]
            elif kind == "splice":
                other = seeds[rng.choice(names)]
                out = bytearray(data[:rng.randrange(len(data) + 1)] + other[rng.randrange(len(other) + 1):])
            else:
                for _ in range(rng.randint(1, 4)):
                    i = rng.choice(covered)
                    out[i] = rng.choice(INTERESTING) if rng.random() < 0.5 else (out[i] + rng.choice((1, -1, 0x40))) & 0xFF
                rechain(out, checks)
            yield f"{os.path.splitext(os.path.basename(name))[0]}-{kind}-{n:05d}", kind, bytes(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("seeds", nargs="+")
    ap.add_argument("--out", required=True)
    ap.add_argument("--per-seed", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    seeds = {p: open(p, "rb").read() for p in args.seeds}
    os.makedirs(args.out, exist_ok=True)
    n = 0
    for name, _, data in mutants(seeds, args.per_seed, args.seed):
        with open(os.path.join(args.out, name + ".brdfz"), "wb") as f:
            f.write(data)
        n += 1
    print(f"{n} mutants in {args.out}")


if __name__ == "__main__":
    main()
