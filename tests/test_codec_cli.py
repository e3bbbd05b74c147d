"""encode/decode end to end through the real CLI, the shipped model and ONNX Runtime.

``brdfz``: the installed entry point in a subprocess (the encode at full settings, stdin and stdout
as pipes, exit codes); ``main``: the same entry point in this process (exit codes and stderr as
users see them, bytes as in a process)."""

import os

import numpy as np
import pytest

from brdfz.brdf import merl_geometric_mask
from brdfz.formats.merl import FILE_BYTES, merl_bytes, read_merl
from helpers import analytic_files, brdfz as _brdfz, cli as run, run_main


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("codec")
    analytic_files(d, ["ggx-red-plastic", "lambert-terracotta"])
    return d


def brdfz(*args, input=None):
    """The installed entry point in a subprocess: exit codes and stderr exactly as users see them."""
    return _brdfz(*args, input=input, text=False, timeout=600)


def main(*args):
    """The entry point in this process; stdout and stderr as bytes, as ``brdfz`` gives them."""
    return run_main(*args, text=False)


def log_rmse(a, b, weighted: bool = False):
    """RMSE of log(1 + f_r) above the horizon; ``weighted``: by 0.05 + cos_i cos_o (what a render sees)."""
    from brdfz.brdf import merl_grid_angles
    from brdfz.geometry import cos_terms

    m = merl_geometric_mask()
    se = np.mean((np.log1p(a.rgb[m]) - np.log1p(b.rgb[m])) ** 2, axis=1)
    w = np.ones_like(se)
    if weighted:
        th, td, pd = merl_grid_angles()
        ci, co = cos_terms(th[m], td[m], pd[m])
        w = 0.05 + np.clip(ci * co, 0, 1)
    return float(np.sqrt(np.sum(w * se) / np.sum(w)))


FAST = ["--no-refine", "--no-correction", "--fraction", "0.01"]  # for what does not depend on the fit


@pytest.fixture(scope="module")
def encoded(work):
    """``brdfz encode FILE`` at its defaults."""
    src = work / "ggx-red-plastic.binary"
    r = brdfz("encode", src, "--json")
    assert r.returncode == 0, r.stderr.decode()
    return work / "ggx-red-plastic.brdfz"


@pytest.fixture(scope="module", params=["fast", pytest.param("defaults", marks=pytest.mark.slow)])
def any_encoded(request, tmp_path_factory):
    """``brdfz encode FILE``, with few settings (in a folder of its own) and at its defaults."""
    if request.param == "defaults":
        return request.getfixturevalue("encoded")
    d = tmp_path_factory.mktemp("codec-fast")
    src = analytic_files(d, ["ggx-red-plastic"])[0]
    r = brdfz("encode", src, *FAST, "--json")
    assert r.returncode == 0, r.stderr.decode()
    return d / "ggx-red-plastic.brdfz"


def test_encode_keeps_input_and_writes_a_small_archive(any_encoded):
    encoded = any_encoded
    assert encoded.with_suffix(".binary").exists()
    assert 60 < encoded.stat().st_size < 400
    r = run("info", encoded, "--json")
    assert r.exit_code == 0 and '"latent"' in r.output


@pytest.mark.slow  # the quality of brdfz encode's defaults
def test_decode_reproduces_the_table(work, encoded, tmp_path):
    out = tmp_path / "dec.binary"
    r = brdfz("decode", encoded, "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    assert out.stat().st_size == FILE_BYTES
    dec, ref = read_merl(str(out)), read_merl(str(work / "ggx-red-plastic.binary"))
    assert np.array_equal(dec.valid, merl_geometric_mask())
    assert np.all(dec.stored[~dec.valid] == -1.0)
    # What the entry is judged by: its renders. A GGX lobe is far from the measured materials the
    # released model learned, and the encoder keeps what renders best, not what fits the table:
    # measured 29.3 dB (default environment, 64x64, 64 lights; the encoder's own latent renders at
    # 15.6 dB under the CHECK environments, the kept refined+correction at 30.1), a log-RMSE of 0.56
    # over all entries and 0.22 weighted by 0.05 + cos_i cos_o. A decode bug (wrong bins, scale,
    # mapping or correction) costs far more.
    from brdfz.bench.envmap import default_envmap
    from brdfz.bench.render import LitSphere, psnr

    lit = LitSphere(default_envmap(), 64, 64)
    assert psnr(lit.render(ref), lit.render(dec, ref.valid)) > 27
    assert log_rmse(dec, ref, weighted=True) < 0.3


@pytest.mark.slow
def test_encoding_is_deterministic(work, encoded, tmp_path):
    again = tmp_path / "again.brdfz"
    assert brdfz("encode", work / "ggx-red-plastic.binary", "-o", again).returncode == 0
    assert again.read_bytes() == encoded.read_bytes()


@pytest.mark.parametrize("settings", [FAST, pytest.param([], marks=pytest.mark.slow)], ids=["fast", "defaults"])
def test_stdin_to_stdout(work, settings, tmp_path, request):
    data = (work / "ggx-red-plastic.binary").read_bytes()
    r = brdfz("encode", "-", "--name", "ggx-red-plastic", *settings, input=data)
    assert r.returncode == 0, r.stderr.decode()
    from brdfz.archive import Archive, read_archive

    piped = Archive.from_bytes(r.stdout).entries[0]
    if settings:  # the file encoded with the same settings, in this process
        same = tmp_path / "same.brdfz"
        assert main("encode", work / "ggx-red-plastic.binary", *settings, "-o", same).returncode == 0
    else:
        same = request.getfixturevalue("encoded")
    from_file = read_archive(str(same)).entries[0]
    assert piped.name == from_file.name and np.array_equal(piped.z, from_file.z)


def test_never_overwrites_without_force(any_encoded):
    encoded = any_encoded
    before = encoded.read_bytes()
    r = brdfz("encode", encoded.with_suffix(".binary"))
    assert r.returncode == 1
    assert b"already exists" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert encoded.read_bytes() == before


@pytest.mark.parametrize("damage", ["truncate", "nan", "dims"])
def test_bad_input_one_line_error_no_output(tmp_path, damage, analytic_tables):
    data = bytearray(merl_bytes(analytic_tables["lambert-white"]))
    if damage == "truncate":
        data = data[:1000]
    elif damage == "nan":
        data[12 + 800:12 + 808] = np.array([np.nan], "<f8").tobytes()
    else:
        data[0:4] = np.array([91], "<i4").tobytes()
    bad = tmp_path / "bad.binary"
    bad.write_bytes(bytes(data))
    r = main("encode", bad)
    err = r.stderr.decode().strip()
    assert r.returncode == 1 and len(err.splitlines()) == 1 and "bad.binary" in err
    assert "Traceback" not in err
    assert sorted(os.listdir(tmp_path)) == ["bad.binary"]


def test_wrong_model_hash_is_a_clean_error(tmp_path):
    from brdfz.archive import Archive, LatentEntry, write_archive

    p = tmp_path / "alien.brdfz"
    write_archive(Archive([LatentEntry("x", np.zeros(7, np.float32), b"\1" * 32, "other-model", {})]), str(p))
    r = brdfz("decode", p)
    assert r.returncode == 1 and b"other-model" in r.stderr
    assert not (tmp_path / "alien.binary").exists()


@pytest.mark.slow  # two encodes, three table decodes
def test_library_embedded_model_and_formats(work, tmp_path):
    lib = tmp_path / "lib.brdfz"
    r = main("encode", work / "ggx-red-plastic.binary", work / "lambert-terracotta.binary", "-o", lib,
             "--embed-model", "--no-refine")
    assert r.returncode == 0, r.stderr.decode()
    names = run("ls", lib).output.split()
    assert "ggx-red-plastic" in names and "lambert-terracotta" in names
    r = main("decode", lib)
    assert r.returncode == 1 and b"--all" in r.stderr
    r = main("decode", lib, "--all", "-o", tmp_path / "tables", "--format", "npy")
    assert r.returncode == 0, r.stderr.decode()
    arr = np.load(tmp_path / "tables" / "lambert-terracotta.npy")
    assert arr.shape == (90, 90, 180, 3) and np.isnan(arr[~merl_geometric_mask()]).all()
    # the embedded decoder is the shipped one: it decodes the same table
    r = main("decode", lib, "-e", "lambert-terracotta", "-o", tmp_path / "t.exr", "--format", "exr")
    assert r.returncode == 0 and (tmp_path / "t.exr").stat().st_size > 1000


@pytest.mark.slow
def test_sparse_input_still_encodes(work, tmp_path):
    out = tmp_path / "sparse.brdfz"
    r = main("encode", work / "lambert-terracotta.binary", "--fraction", "0.01", "-o", out, "--metadata", "full")
    assert r.returncode == 0, r.stderr.decode()
    from brdfz.archive import read_archive

    e = read_archive(str(out)).entries[0]
    assert e.metadata["extra"]["observations"] < 0.011 * merl_geometric_mask().sum()
