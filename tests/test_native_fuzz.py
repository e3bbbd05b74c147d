"""Fuzzing the C reader: thousands of corrupted golden archives through the fuzz driver built with
AddressSanitizer and UndefinedBehaviorSanitizer (-fno-sanitize-recover=all, leak checking on):
no crash, no sanitizer report, no corrupted-CRC file accepted, and on the mutants whose check
values were recomputed the same verdict (category) as brdfz's Python reader."""

from __future__ import annotations

import glob
import importlib.util
import os
import subprocess

import pytest

from native_support import NATIVE, VECTORS, compiler, make, need_zstd_header

PER_SEED = 80  # x 28 golden files = 2,240 archives


def _mutate_module():
    spec = importlib.util.spec_from_file_location("brdfz_native_mutate", os.path.join(NATIVE, "fuzz", "mutate.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _python_verdict(data: bytes) -> str:
    from brdfz.archive import Archive, ArchiveError

    names = {
        "BadMagicError": "bad_magic", "TruncatedError": "truncated", "UnsupportedVersionError": "unsupported_version",
        "ChecksumError": "checksum", "ReservedBitError": "reserved_bit", "LimitError": "limit",
        "UnknownKindError": "unknown_kind", "InvalidFieldError": "invalid_field", "TrailingDataError": "trailing_data",
        "CompressionError": "compression", "MetadataError": "metadata", "ModelHashError": "model_hash",
    }
    try:
        Archive.from_bytes(data)
    except ArchiveError as e:
        return names[type(e).__name__]
    return "ok"


def test_fuzzed_archives_under_asan_and_ubsan(tmp_path):
    cc = compiler()
    need_zstd_header(cc, str(tmp_path))
    build = str(tmp_path / "fuzz-build")
    make(build, "fuzz", CC=cc)
    mutate = _mutate_module()
    seeds = {p: open(p, "rb").read() for p in sorted(glob.glob(os.path.join(VECTORS, "golden", "*.brdfz")))}
    assert len(seeds) >= 25
    originals = set(seeds.values())
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    kinds, contents = {}, {}
    for name, kind, data in mutate.mutants(seeds, PER_SEED, seed=20261218):
        path = str(corpus / f"{name}.brdfz")
        with open(path, "wb") as f:
            f.write(data)
        kinds[path], contents[path] = kind, data
    assert len(kinds) >= 2000
    listing = tmp_path / "list.txt"
    listing.write_text("\n".join(kinds) + "\n")
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=1", UBSAN_OPTIONS="print_stacktrace=1")
    r = subprocess.run([os.path.join(build, "fuzz_files"), str(listing)], capture_output=True, text=True, env=env,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-4000:]
    assert r.stderr == ""  # no sanitizer report of any kind
    verdicts = dict(reversed(line.split(" ", 1)) for line in r.stdout.splitlines())
    assert set(verdicts) == set(kinds)

    silent = [p for p, k in kinds.items() if k != "field" and verdicts[p] == "ok" and contents[p] not in originals]
    assert not silent, f"corrupted files accepted: {silent[:5]}"
    differ = [(os.path.basename(p), verdicts[p], _python_verdict(contents[p])) for p, k in kinds.items() if k == "field"]
    differ = [d for d in differ if d[1] != d[2]]
    assert not differ, f"C and Python readers disagree (file, C, Python): {differ[:10]}"
    # the recomputed checks must take a good share of the mutants past the CRC
    past_crc = [p for p, k in kinds.items() if k == "field" and verdicts[p] != "checksum"]
    assert len(past_crc) > len(kinds) // 4
