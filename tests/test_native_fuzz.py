"""Fuzzing the C reader: thousands of corrupted golden archives through the fuzz driver built with
AddressSanitizer and UndefinedBehaviorSanitizer (-fno-sanitize-recover=all, leak checking on):
no crash, no sanitizer report, no corrupted-CRC file accepted, and on the mutants whose check
values were recomputed the same verdict (category) as brdfz's Python reader; the same for mutants
of the residual networks of latent entries."""

from __future__ import annotations

import glob
import importlib.util
import os
import subprocess

import pytest

from native_support import NATIVE, VECTORS, compiler, make, need_zstd_header, python_verdict

PER_SEED = 80  # x 30 golden files = 2,400 archives

pytestmark = pytest.mark.slow  # fuzzing at scale, with a sanitizer build of its own


def _mutate_module():
    spec = importlib.util.spec_from_file_location("brdfz_native_mutate", os.path.join(NATIVE, "fuzz", "mutate.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def fuzz_driver(tmp_path_factory) -> str:
    """The fuzz driver, built once for the module with ASan and UBSan."""
    cc = compiler()
    tmp = str(tmp_path_factory.mktemp("fuzz-build"))
    need_zstd_header(cc, tmp)
    build = os.path.join(tmp, "build")
    make(build, "fuzz", CC=cc)
    return os.path.join(build, "fuzz_files")


def _run_driver(driver: str, paths, tmp_path) -> dict:
    """{path: verdict} of the fuzz driver over paths; no crash, no sanitizer report."""
    listing = tmp_path / "list.txt"
    listing.write_text("\n".join(paths) + "\n")
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=1", UBSAN_OPTIONS="print_stacktrace=1")
    r = subprocess.run([driver, str(listing)], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-4000:]
    assert r.stderr == ""  # no sanitizer report of any kind
    verdicts = dict(reversed(line.split(" ", 1)) for line in r.stdout.splitlines())
    assert set(verdicts) == set(paths)
    return verdicts


def test_fuzzed_archives_under_asan_and_ubsan(tmp_path, fuzz_driver):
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
    verdicts = _run_driver(fuzz_driver, list(kinds), tmp_path)

    silent = [p for p, k in kinds.items() if k != "field" and verdicts[p] == "ok" and contents[p] not in originals]
    assert not silent, f"corrupted files accepted: {silent[:5]}"
    differ = [(os.path.basename(p), verdicts[p], python_verdict(contents[p])[0]) for p, k in kinds.items() if k == "field"]
    differ = [d for d in differ if d[1] != d[2]]
    assert not differ, f"C and Python readers disagree (file, C, Python): {differ[:10]}"
    # the recomputed checks must take a good share of the mutants past the CRC
    past_crc = [p for p, k in kinds.items() if k == "field" and verdicts[p] != "checksum"]
    assert len(past_crc) > len(kinds) // 4


RESIDUAL_SEEDS = ("v2-latent-residual.brdfz", "v2-latent-residual-correction.brdfz")


def test_fuzzed_residual_networks_match_the_python_reader(tmp_path, fuzz_driver):
    """Bytes overwritten only in the residual fields of the golden residual latents (Correction_Kind
    included; check values recomputed): under the sanitizers, the C verdict of every mutant is
    brdfz's Python reader's, and some of each category the residual rules give turn up."""
    import random

    from native_support import v2_records

    mutate = _mutate_module()
    rng = random.Random(20261218)
    corpus = tmp_path / "residual-corpus"
    corpus.mkdir()
    contents = {}
    for seed in RESIDUAL_SEEDS:
        data = open(os.path.join(VECTORS, "golden", seed), "rb").read()
        header, records = v2_records(data)
        body = records[0]["body"]
        need = 3 + body[1] * (4 if body[2] == 1 else 2)  # Model_Index (one byte), d, Z_Dtype, Z
        start = need + 2 + 2 * body[need + 1]  # the residual fields
        head = start + 3 + 2 * (body[start + 2] + 1) + 6  # to the end of the frame header
        at = data.index(body)
        checks = mutate.check_offsets(data)
        for n in range(200):
            out = bytearray(data)
            for _ in range(rng.randint(1, 3)):
                where = rng.random()  # Correction_Kind; Arch to the frame header; anywhere in the residual
                i = at + (need if where < 0.1 else rng.randrange(start, head) if where < 0.55 else
                          rng.randrange(start, len(body)))
                out[i] = rng.choice(mutate.INTERESTING) if rng.random() < 0.5 else (out[i] + rng.choice((1, -1, 0x40))) & 0xFF
            mutate.rechain(out, checks)
            path = str(corpus / f"{seed[:-6]}-{n:03d}.brdfz")
            with open(path, "wb") as f:
                f.write(out)
            contents[path] = bytes(out)
    verdicts = _run_driver(fuzz_driver, list(contents), tmp_path)
    python = {p: python_verdict(d)[0] for p, d in contents.items()}
    differ = [(os.path.basename(p), verdicts[p], python[p]) for p in contents if verdicts[p] != python[p]]
    assert not differ, f"C and Python readers disagree (file, C, Python): {differ[:10]}"
    seen = set(verdicts.values())
    assert {"ok", "invalid_field", "compression"} <= seen, seen
