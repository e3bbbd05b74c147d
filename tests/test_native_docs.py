"""docs/native.md's C example compiles against the library and runs on a golden vector."""

from __future__ import annotations

import os
import re
import subprocess

import pytest

from native_support import NATIVE, REPO, VECTORS, build_native, compiler


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    return build_native(tmp_path_factory)


def test_the_documented_example_compiles_and_runs(native, tmp_path):
    text = open(os.path.join(REPO, "docs", "native.md")).read()
    (snippet,) = re.findall(r"```c\n(.*?)```", text, re.S)
    src = tmp_path / "example.c"
    src.write_text(snippet)
    exe = str(tmp_path / "example")
    cc = compiler()
    r = subprocess.run([cc, "-std=c99", "-Wall", "-Werror", f"-I{os.path.join(NATIVE, 'include')}", str(src),
                        native.static, "-lzstd", "-lm", "-o", exe], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([exe, os.path.join(VECTORS, "golden", "v2-library.brdfz")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].startswith("0 brdfz-np-7d-v1 kind=3")
    assert any(line.startswith("  f_r = ") for line in lines)
    r = subprocess.run([exe, os.path.join(VECTORS, "malformed", "entry-check-flipped.brdfz")], capture_output=True,
                       text=True)
    assert r.returncode == 1 and ": checksum: " in r.stderr


def test_brdfz_native_path_points_at_the_makefile():
    r = subprocess.run(["brdfz", "native", "--path"], capture_output=True, text=True)
    assert r.returncode == 0
    assert os.path.samefile(r.stdout.strip(), NATIVE) and os.path.isfile(os.path.join(r.stdout.strip(), "Makefile"))
    r = subprocess.run(["brdfz", "native", "--cflags"], capture_output=True, text=True)
    assert r.stdout.strip() == f"-I{os.path.join(NATIVE, 'include')}"
