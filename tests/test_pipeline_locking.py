"""Concurrent library writers (real ``brdfz add``/``rm`` processes) never lose an update."""

from __future__ import annotations

import hashlib
import os
import signal
import threading
import time

import numpy as np
import pytest

from brdfz.archive import Archive, LatentEntry, UnknownEntry, read_archive, write_archive
from brdfz.archive.lock import library_lock
from helpers import brdfz, brdfz_process

SHA = hashlib.sha256(b"a model nobody embeds").digest()
WRITERS, ROUNDS = 8, 3


def latent(name: str, seed: int) -> LatentEntry:
    return LatentEntry(name, np.random.default_rng(seed).normal(size=7), SHA, "np-v1")


def one_entry_archive(folder, name: str, seed: int) -> str:
    path = os.path.join(folder, name + ".brdfz")
    write_archive(Archive([latent(name, seed)]), path)
    return path


class TornReader(threading.Thread):
    """Reads the library in a loop while writers run: every read must be a whole, valid archive."""

    def __init__(self, path):
        super().__init__(daemon=True)
        self.path, self.reads, self.torn, self.stop = path, 0, [], threading.Event()

    def run(self):
        while not self.stop.is_set():
            try:
                read_archive(self.path)
                self.reads += 1
            except Exception as e:  # noqa: BLE001 - any failure to read is a torn file
                self.torn.append(repr(e))


@pytest.mark.slow  # 24 processes
def test_eight_concurrent_writers_three_rounds_lose_nothing(tmp_path):
    lib = tmp_path / "lib.brdfz"
    # Entries the removers take out, one per (writer, round); the adders bring new ones.
    old = [f"old-{w}-{r}" for w in range(WRITERS) for r in range(ROUNDS)]
    write_archive(Archive([latent(n, i) for i, n in enumerate(old)]), str(lib))
    expected = set(old)
    reader = TornReader(str(lib))
    reader.start()
    try:
        for r in range(ROUNDS):
            procs = []
            for w in range(WRITERS):
                if (w + r) % 2 == 0:
                    name = f"new-{w}-{r}"
                    src = one_entry_archive(tmp_path, name, 1000 + 10 * w + r)
                    procs.append(brdfz_process("add", lib, src, cwd=tmp_path))
                    expected.add(name)
                else:
                    procs.append(brdfz_process("rm", lib, f"old-{w}-{r}", cwd=tmp_path))
                    expected.discard(f"old-{w}-{r}")
            for p in procs:
                out, err = p.communicate(timeout=120)
                assert p.returncode == 0, err.decode()
                assert err == b""
    finally:
        reader.stop.set()
        reader.join()
    names = read_archive(str(lib)).names()
    assert len(names) == len(set(names))
    assert set(names) == expected  # every expected entry, no unexpected one
    assert reader.torn == [] and reader.reads > 0
    leftovers = [n for n in os.listdir(tmp_path) if n.startswith(".") or n.endswith(".lock")]
    assert leftovers == []


def test_a_writer_killed_mid_write_leaves_whole_entries_only(tmp_path):
    lib = tmp_path / "lib.brdfz"
    # A large incompressible optional entry makes each rewrite take long enough to be caught in it.
    ballast = UnknownEntry("ballast", 200, np.random.default_rng(0).bytes(48 << 20))
    write_archive(Archive([latent("keep", 1), ballast]), str(lib))
    before = lib.read_bytes()
    src = one_entry_archive(tmp_path, "victim", 2)
    caught = False
    for _ in range(5):
        p = brdfz_process("add", lib, src, cwd=tmp_path)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and p.poll() is None:
            if any(n.startswith(".lib.brdfz.") and n.endswith(".tmp") for n in os.listdir(tmp_path)):
                p.send_signal(signal.SIGKILL)
                caught = True
                break
            time.sleep(0.001)
        p.wait(timeout=60)
        if caught:
            break
        # Finished before we saw its temp file: undo and try again.
        assert brdfz("rm", lib, "victim", cwd=tmp_path).returncode == 0
    assert caught, "never caught the writer in the middle of its write"
    assert p.returncode == -signal.SIGKILL
    # The library is the old one or the old one plus the whole new entry, never a mix.
    after = read_archive(str(lib))
    assert after.names() in (["keep", "ballast"], ["keep", "ballast", "victim"])
    if after.names() == ["keep", "ballast"]:
        assert lib.read_bytes() == before
    # The next writer is not blocked by the dead one and clears its temporary file.
    other = one_entry_archive(tmp_path, "next", 3)
    t0 = time.monotonic()
    r = brdfz("add", "-f", lib, other, src, cwd=tmp_path, timeout=120)
    assert r.returncode == 0, r.stderr
    assert time.monotonic() - t0 < 60
    assert read_archive(str(lib)).names() == ["keep", "ballast", "victim", "next"] or \
        read_archive(str(lib)).names() == ["keep", "ballast", "next", "victim"]
    assert [n for n in os.listdir(tmp_path) if n.endswith(".tmp") or n.endswith(".lock")] == []


def test_a_lock_held_too_long_is_a_one_line_error_and_nothing_is_written(tmp_path):
    lib = tmp_path / "lib.brdfz"
    write_archive(Archive([latent("a", 1)]), str(lib))
    before = lib.read_bytes()
    src = one_entry_archive(tmp_path, "b", 2)
    with library_lock(str(lib)):
        t0 = time.monotonic()
        r = brdfz("add", "--wait", "0.5", lib, src, cwd=tmp_path, timeout=60)
        waited = time.monotonic() - t0
    assert r.returncode == 1
    assert r.stderr.count("\n") == 1 and r.stderr.startswith(f"brdfz: error: {lib}: ")
    assert "lib.brdfz.lock" in r.stderr and "--wait" in r.stderr
    assert "Traceback" not in r.stderr and waited >= 0.5
    assert lib.read_bytes() == before


@pytest.mark.parametrize("verb", ["add", "rm"])
def test_waiting_writers_go_on_once_the_lock_is_free(tmp_path, verb):
    lib = tmp_path / "lib.brdfz"
    write_archive(Archive([latent("a", 1), latent("b", 2)]), str(lib))
    args = [one_entry_archive(tmp_path, "c", 3)] if verb == "add" else ["b"]
    with library_lock(str(lib)):
        p = brdfz_process(verb, lib, *args, cwd=tmp_path)
        time.sleep(1.0)
        assert p.poll() is None  # still waiting, not skipped
    out, err = p.communicate(timeout=60)
    assert p.returncode == 0, err.decode()
    assert read_archive(str(lib)).names() == (["a", "b", "c"] if verb == "add" else ["a"])
