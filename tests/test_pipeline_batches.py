"""Batch encodes that survive bad inputs, resume with --update, and merge into the same bytes.

Worker processes (-j), kill -9 and the bytes of separate processes go through real processes; the
rest runs the command in this process."""

from __future__ import annotations

import json
import os
import signal
import time

import pytest

from brdfz.archive import read_archive
from brdfz.batch.digest import entry_digest
from helpers import analytic_files, brdfz_process, run_main
from helpers import brdfz as _brdfz

# Small and fast: 1% of a table's observations, no refinement (what matters here is the batch).
FAST = ["--no-refine", "--no-correction", "--fraction", "0.01"]


def brdfz(*args, cwd):
    """A real process (-j N starts worker processes; kill -9 needs one)."""
    return _brdfz(*args, cwd=cwd)


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    return analytic_files(tmp_path_factory.mktemp("tables"), ["lambert-terracotta", "ggx-red-plastic"])


def batch_inputs(folder, tables, count: int) -> list[str]:
    """``count`` inputs named m00.binary, m01.binary, ... (links to two real tables)."""
    names = []
    for i in range(count):
        p = folder / f"m{i:02d}.binary"
        os.symlink(tables[i % 2], p)
        names.append(p.name)
    return names


@pytest.mark.slow
def test_a_batch_of_20_with_2_corrupted_writes_18_and_names_the_2(tmp_path, tables):
    inputs = batch_inputs(tmp_path, tables, 20)
    os.unlink(tmp_path / inputs[5])
    (tmp_path / inputs[5]).write_bytes(open(tables[0], "rb").read()[:5000])  # truncated table
    os.unlink(tmp_path / inputs[13])
    (tmp_path / inputs[13]).write_bytes(b"not a BRDF at all\n" * 10)
    r = brdfz("encode", *FAST, "-j", "2", "--json", "-o", "lib.brdfz", *inputs, cwd=tmp_path)
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    failed_lines = [ln for ln in lines if ln.startswith("brdfz: error: m")]
    assert len(failed_lines) == 2
    assert failed_lines[0].startswith("brdfz: error: m05.binary: ") or failed_lines[1].startswith("brdfz: error: m05.binary: ")
    assert any(ln.startswith("brdfz: error: m13.binary: ") for ln in failed_lines)
    assert lines[-1] == "brdfz: error: 2 of 20 inputs failed (18 encoded)"
    assert "Traceback" not in r.stderr
    rows = json.loads(r.stdout)
    assert [x["input"] for x in rows if x["status"] == "failed"] == ["m05.binary", "m13.binary"]
    assert all(x["error"].startswith(x["input"] + ": ") for x in rows if x["status"] == "failed")
    lib = read_archive(str(tmp_path / "lib.brdfz"))
    assert lib.names() == [f"m{i:02d}" for i in range(20) if i not in (5, 13)]  # input order


@pytest.mark.parametrize("count, jobs", [(2, (1, 2)), pytest.param(4, (1, 2, 0), marks=pytest.mark.slow)])
def test_encode_bytes_are_the_same_for_every_j(tmp_path, tables, count, jobs):
    inputs = batch_inputs(tmp_path, tables, count)
    outs = []
    for j in jobs:
        r = brdfz("encode", *FAST, "-q", "-j", j, "-o", f"j{j}.brdfz", *inputs, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        assert r.stderr == ""
        outs.append((tmp_path / f"j{j}.brdfz").read_bytes())
    assert all(out == outs[0] for out in outs)
    assert read_archive(str(tmp_path / "j1.brdfz")).names() == [f"m{i:02d}" for i in range(count)]


@pytest.mark.slow
def test_update_skips_what_is_done_and_resumes_to_the_same_bytes(tmp_path, tables):
    # no worker processes here: the command runs in this process (the kill -9 test below needs one)
    inputs = batch_inputs(tmp_path, tables, 4)
    whole = run_main("encode", *FAST, "-u", "--embed-model", "-o", "whole.brdfz", *inputs, cwd=tmp_path)
    assert whole.returncode == 0, whole.stderr
    lib = read_archive(str(tmp_path / "whole.brdfz"))
    assert lib.names()[:4] == ["m00", "m01", "m02", "m03"] and lib.entries[4].kind == "model"
    assert all(entry_digest(e) for e in lib.entries[:4])
    # An "interrupted" batch: the first two only; then the whole list again.
    part = run_main("encode", *FAST, "-u", "--embed-model", "-o", "resumed.brdfz", *inputs[:2], cwd=tmp_path)
    assert part.returncode == 0, part.stderr
    again = run_main("encode", *FAST, "-u", "--embed-model", "--json", "-o", "resumed.brdfz", *inputs, cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    status = [r["status"] for r in json.loads(again.stdout)]
    assert status == ["up to date", "up to date", "encoded", "encoded"]
    assert (tmp_path / "resumed.brdfz").read_bytes() == (tmp_path / "whole.brdfz").read_bytes()
    # Nothing new: nothing encoded, the file untouched.
    before = os.stat(tmp_path / "whole.brdfz").st_mtime_ns
    same = run_main("encode", *FAST, "-u", "--embed-model", "--json", "-o", "whole.brdfz", *inputs, cwd=tmp_path)
    assert same.returncode == 0 and {r["status"] for r in json.loads(same.stdout)} == {"up to date"}
    assert os.stat(tmp_path / "whole.brdfz").st_mtime_ns == before
    # Other settings are other entries: re-encoded in place.
    other = run_main("encode", "--no-refine", "--no-correction", "--fraction", "0.02", "-u", "--json",
                     "-o", "whole.brdfz", inputs[1], cwd=tmp_path)
    assert [r["status"] for r in json.loads(other.stdout)] == ["encoded"]
    assert read_archive(str(tmp_path / "whole.brdfz")).names() == lib.names()


def test_an_existing_library_needs_update_or_f(tmp_path, tables):
    inputs = batch_inputs(tmp_path, tables, 2)
    assert run_main("encode", *FAST, "-o", "lib.brdfz", inputs[0], cwd=tmp_path).returncode == 0
    before = (tmp_path / "lib.brdfz").read_bytes()
    r = run_main("encode", *FAST, "-o", "lib.brdfz", inputs[1], cwd=tmp_path)
    assert r.returncode == 1
    assert r.stderr == "brdfz: error: lib.brdfz: already exists; use -f to overwrite or -u to add to it\n"
    assert (tmp_path / "lib.brdfz").read_bytes() == before


@pytest.mark.slow
def test_kill_9_during_an_update_batch_leaves_whole_entries_and_a_rerun_finishes(tmp_path, tables):
    inputs = batch_inputs(tmp_path, tables, 6)
    ref = brdfz("encode", *FAST, "-u", "-j", "1", "-o", "ref.brdfz", *inputs, cwd=tmp_path)
    assert ref.returncode == 0, ref.stderr
    p = brdfz_process("encode", *FAST, "-u", "-j", "1", "-o", "lib.brdfz", *inputs, cwd=tmp_path, stdout=None)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not (tmp_path / "lib.brdfz").exists():
        time.sleep(0.02)
    time.sleep(0.5)  # well into the next inputs
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=60)
    names = read_archive(str(tmp_path / "lib.brdfz")).names()
    assert 1 <= len(names) and names == [f"m{i:02d}" for i in range(len(names))]  # a prefix, whole entries
    r = brdfz("encode", *FAST, "-u", "--json", "-o", "lib.brdfz", *inputs, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert [x["status"] for x in json.loads(r.stdout)][:len(names)] == ["up to date"] * len(names)
    assert (tmp_path / "lib.brdfz").read_bytes() == (tmp_path / "ref.brdfz").read_bytes()


@pytest.mark.slow
def test_parts_merged_with_add_sort_give_the_same_bytes_in_any_order(tmp_path, tables):
    inputs = batch_inputs(tmp_path, tables, 4)
    for part, chunk in (("p1", inputs[:2]), ("p2", inputs[2:])):
        assert brdfz("encode", *FAST, "--embed-model", "-o", f"{part}.brdfz", *chunk, cwd=tmp_path).returncode == 0
    assert brdfz("add", "--sort", "ab.brdfz", "p1.brdfz", "p2.brdfz", cwd=tmp_path).returncode == 0
    assert brdfz("add", "--sort", "ba.brdfz", "p2.brdfz", cwd=tmp_path).returncode == 0
    assert brdfz("add", "--sort", "ba.brdfz", "p1.brdfz", cwd=tmp_path).returncode == 0
    assert (tmp_path / "ab.brdfz").read_bytes() == (tmp_path / "ba.brdfz").read_bytes()
    # ... and the same bytes as one machine encoding the whole (sorted) list.
    assert brdfz("encode", *FAST, "--embed-model", "-o", "one.brdfz", *inputs, cwd=tmp_path).returncode == 0
    assert (tmp_path / "one.brdfz").read_bytes() == (tmp_path / "ab.brdfz").read_bytes()
