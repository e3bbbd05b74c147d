"""NVIDIA MDL ``.mbsdf``: ``brdfz decode --format mbsdf`` writes what MDL reads, ``brdfz encode x.mbsdf``
reads it back, and damaged files are one-line errors (docs/mdl.md)."""

import os
import struct
import subprocess
import sys

import numpy as np
import pytest

import brdfz
from brdfz.bench.demo import demo_file
from brdfz.brdf import merl_geometric_mask, merl_grid_angles
from brdfz.formats.mbsdf import mbsdf_bytes, parse_mbsdf

DEMO = "colodur_azure_4e_rgb"


def cli(*args, cwd=None):
    """The real command line in a subprocess: exit status and stderr as users see them."""
    return subprocess.run([sys.executable, "-m", "brdfz.cli.main", *map(str, args)], capture_output=True,
                          timeout=300, cwd=cwd)


def sdk_read(data: bytes):
    """A minimal reader written from the MDL SDK's parser (io/scene/bsdf_measurement): the magic
    line, metadata lines skipped up to MBSDF_DATA_REFLECTION=, then uint32 type, res_theta, res_phi
    and float32 values indexed (theta_in, theta_out, phi[, channel]), and nothing after."""
    lines = data.split(b"\n")
    assert lines[0] == b"NVIDIA ARC MBSDF V1"
    pos = len(lines[0]) + 1
    for line in lines[1:]:
        pos += len(line) + 1
        if line in (b"MBSDF_DATA=", b"MBSDF_DATA_REFLECTION="):
            break
    kind, nt, npf = struct.unpack_from("<3I", data, pos)
    ch = 3 if kind == 1 else 1
    n = nt * nt * npf * ch
    assert pos + 12 + 4 * n == len(data)
    return kind, nt, npf, np.frombuffer(data, "<f4", n, pos + 12).reshape(nt, nt, npf, ch)


def cell_directions(nt, npf):
    """Unit (w_in, w_out) at the cell centres, MDL's (theta_in, theta_out, phi) order."""
    t = (np.arange(nt) + 0.5) * (np.pi / 2) / nt
    p = (np.arange(npf) + 0.5) * np.pi / npf
    ti, to, pd = np.meshgrid(t, t, p, indexing="ij")
    w_in = np.stack([np.sin(ti), 0 * ti, np.cos(ti)], -1).reshape(-1, 3)
    w_out = np.stack([np.sin(to) * np.cos(pd), np.sin(to) * np.sin(pd), np.cos(to)], -1).reshape(-1, 3)
    return w_in, w_out


def close_in_float32(vals, ref):
    """Within a few float32 ulps of each value, or of the largest one where values are tiny."""
    eps = 2.0 ** -20  # 8 ulps
    np.testing.assert_allclose(vals, ref, rtol=eps, atol=eps * float(np.max(ref)))


def log_rmse(a, b, weighted=True):
    """RMSE of log(1 + f_r) over the MERL bins above the horizon, weighted by 0.05 + cos_i cos_o."""
    from brdfz.geometry import cos_terms

    m = merl_geometric_mask()
    se = np.mean((np.log1p(np.clip(a[m], 0, None)) - np.log1p(np.clip(b[m], 0, None))) ** 2, axis=1)
    w = np.ones_like(se)
    if weighted:
        ci, co = cos_terms(*(g[m] for g in merl_grid_angles()))
        w = 0.05 + np.clip(ci * co, 0, 1)
    return float(np.sqrt(np.sum(w * se) / np.sum(w)))


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("mbsdf")
    src = demo_file(DEMO)
    brdfz.Archive([brdfz.encode(src, mode="mainnet", refine=False, finetune_steps=0)]).save(str(d / "mn.brdfz"))
    r = cli("decode", d / "mn.brdfz", "--format", "mbsdf", "-o", d / "mn.mbsdf")
    assert r.returncode == 0, r.stderr.decode()
    return d


@pytest.fixture(scope="module")
def source_table():
    from brdfz.formats.rgl import read_rgl

    return read_rgl(demo_file(DEMO)).to_merl_table().rgb


def test_written_file_is_what_mdl_reads_and_the_entry_at_the_cell_centres(work):
    data = (work / "mn.mbsdf").read_bytes()
    kind, nt, npf, vals = sdk_read(data)
    assert (kind, nt, npf, vals.shape[3]) == (1, 90, 180, 3)
    assert data.startswith(b"NVIDIA ARC MBSDF V1\nMBSDF_DATA_REFLECTION=\n")
    entry = brdfz.open(str(work / "mn.brdfz")).brdfs()[0]
    ref = entry.eval(*cell_directions(nt, npf)).reshape(vals.shape)
    # The entry's own f_r, to float32 rounding: a mainnet network runs in float32, and its last bits
    # may depend on how many pairs go through it at once (the writer's batches are not this one).
    close_in_float32(vals, ref)
    assert np.all(vals >= 0) and vals.max() > 0


@pytest.mark.slow
def test_latent_entry_through_entry_bytes():
    from brdfz.formats.table_output import entry_bytes

    entry = brdfz.encode(demo_file(DEMO), refine=False, correction=False)
    kind, nt, npf, vals = sdk_read(entry_bytes(entry, "mbsdf"))
    assert (kind, nt, npf) == (1, 90, 180)
    ref = entry.eval(*cell_directions(nt, npf)).reshape(vals.shape)
    close_in_float32(vals, ref)


def test_reader_keeps_to_the_entrys_own_error(work, source_table):
    """The file read back (MDL's lookup: reciprocal, trilinear between cell centres) against the
    entry's table differs by less than the entry does from its measurement."""
    entry = brdfz.open(str(work / "mn.brdfz")).brdfs()[0]
    table = entry.table()
    obs = parse_mbsdf((work / "mn.mbsdf").read_bytes(), path="mn.mbsdf").observations()
    assert len(obs) == 90 * 90 * 180 and obs.source_format == "mbsdf"
    m = merl_geometric_mask()
    back = np.full(table.shape, np.nan)
    back[m] = obs.interpolant(*(g[m] for g in merl_grid_angles()))
    own = log_rmse(table, source_table)
    assert log_rmse(back, table) < 0.5 * own, (log_rmse(back, table), own)


def test_encode_decode_round_trip_keeps_to_the_entrys_own_error(work, source_table, tmp_path):
    """encode x.mbsdf, decode again: the new entry stays closer to the entry than the entry is to its
    measurement (measured: weighted log-RMSE 0.001 against the entry's own 0.14)."""
    out = tmp_path / "back.brdfz"
    r = cli("encode", work / "mn.mbsdf", "--mode", "mainnet", "--no-refine", "--finetune-steps", "0", "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    back = brdfz.open(str(out)).brdfs()[0]
    assert back.name == "mn" and back.metadata.get("source_format", "mbsdf") == "mbsdf"
    entry = brdfz.open(str(work / "mn.brdfz")).brdfs()[0]
    table = entry.table()
    own = log_rmse(table, source_table)
    assert log_rmse(back.table(), table) < 0.25 * own, (log_rmse(back.table(), table), own)


@pytest.mark.slow
def test_latent_round_trip_of_a_merl_convention_entry():
    """A latent entry of a MERL-grid source round-trips within its own error; (an RGL source's latent
    does not: the released model reads RGL files in its mean-cosine form, docs/mdl.md)."""
    from brdfz.bench.envmap import default_envmap
    from brdfz.bench.render import LitSphere, psnr
    from brdfz.corpus.analytic import analytic_table

    src = analytic_table("ggx-red-plastic")
    entry = brdfz.encode(src, name="red", refine=False, correction=False)
    from brdfz.formats.table_output import entry_bytes

    back = brdfz.encode(entry_bytes(entry, "mbsdf"), filename="red.mbsdf", refine=False, correction=False)
    lit = LitSphere(default_envmap(), 64, 64)
    r_src, r_entry, r_back = lit.render(src), lit.render(entry.merl_table()), lit.render(back.merl_table())
    assert psnr(r_entry, r_back) > psnr(r_src, r_entry)  # measured 39.6 dB against 16.0 dB


def test_metadata_lines_scalar_blocks_and_transmission():
    vals = np.arange(2 * 2 * 3, dtype=np.float32).reshape(2, 2, 3)
    data = mbsdf_bytes(vals, transmission=np.ones((2, 2, 4)))
    data = data.replace(b"V1\n", b"V1\nsome metadata=1\n\n", 1)
    m = parse_mbsdf(data, path="x.mbsdf")
    assert m.metadata == ["some metadata=1", ""]
    assert m.reflection.channels == 1 and m.transmission.values.shape == (2, 2, 4, 1)
    obs = m.observations()
    assert np.allclose(obs.rgb[:, 0], obs.rgb[:, 2])  # a scalar block in all three channels
    # MDL's reciprocal table: the mean of (i, j, k) and (j, i, k)
    assert np.allclose(obs.rgb[3, 0], 0.5 * (vals[0, 1, 0] + vals[1, 0, 0]))
    only_t = b"NVIDIA ARC MBSDF V1\n" + data[data.index(b"MBSDF_DATA_TRANSMISSION"):]
    with pytest.raises(brdfz.UnsupportedError, match="transmission"):
        parse_mbsdf(only_t, path="t.mbsdf").observations()


def _block(kind=1, nt=2, npf=3, values=None):
    ch = 3 if kind == 1 else 1
    v = np.ones(nt * nt * npf * ch, "<f4") if values is None else np.asarray(values, "<f4")
    return struct.pack("<3I", kind, nt, npf) + v.tobytes()


GOOD = b"NVIDIA ARC MBSDF V1\nMBSDF_DATA_REFLECTION=\n" + _block()
DAMAGED = {
    "magic": GOOD.replace(b"MBSDF V1", b"MBSDF V2"),
    "truncated": GOOD[:-5],
    "header-only": GOOD[:GOOD.index(b"=\n") + 2 + 6],
    "no-block": b"NVIDIA ARC MBSDF V1\njust metadata\n",
    "trailing": GOOD + b"\0\0\0\0",
    "type": b"NVIDIA ARC MBSDF V1\nMBSDF_DATA_REFLECTION=\n" + _block(kind=2),
    "zero-res": b"NVIDIA ARC MBSDF V1\nMBSDF_DATA_REFLECTION=\n" + struct.pack("<3I", 1, 0, 3),
    "huge-res": b"NVIDIA ARC MBSDF V1\nMBSDF_DATA_REFLECTION=\n" + struct.pack("<3I", 1, 0xFFFFFFFF, 0xFFFFFFFF),
    "nan": b"NVIDIA ARC MBSDF V1\nMBSDF_DATA_REFLECTION=\n" + _block(values=[np.nan] + [1.0] * 35),
}


@pytest.mark.parametrize("damage", sorted(DAMAGED))
def test_damaged_files_are_format_errors_naming_the_file(damage):
    with pytest.raises(brdfz.FormatError) as e:
        brdfz.encode(DAMAGED[damage], filename=f"{damage}.mbsdf")
    assert str(e.value).startswith(f"{damage}.mbsdf: ")


@pytest.mark.parametrize("damage", ["magic", "truncated", "huge-res", "nan"])
def test_damaged_mbsdf_via_cli_is_one_line_and_leaves_nothing(tmp_path, damage):
    bad = tmp_path / "bad.mbsdf"
    bad.write_bytes(DAMAGED[damage])
    r = cli("encode", bad)
    err = r.stderr.decode().strip()
    assert r.returncode == 1 and len(err.splitlines()) == 1, err
    assert "bad.mbsdf" in err and "Traceback" not in err
    assert sorted(os.listdir(tmp_path)) == ["bad.mbsdf"]


def test_decode_errors_via_cli_leave_no_output(work, tmp_path):
    out = tmp_path / "x.mbsdf"
    r = cli("decode", work / "mn.brdfz", "--format", "mbsdf", "-e", "nope", "-o", out)
    err = r.stderr.decode().strip()
    assert r.returncode == 1 and err.splitlines() == [f"brdfz: error: {work / 'mn.brdfz'}: entry 'nope' not found"]
    # an unknown format: one line naming the file, exit 1, nothing written
    r = cli("decode", work / "mn.brdfz", "--format", "mbsdfx", "-o", out)
    err = r.stderr.decode().strip()
    assert r.returncode == 1 and err.splitlines() == [
        f"brdfz: error: {work / 'mn.brdfz'}: unknown output format 'mbsdfx' (one of binary, npy, exr, mbsdf, bsdf)"]
    # an existing output is kept without -f, replaced with it
    out.write_bytes(b"keep")
    r = cli("decode", work / "mn.brdfz", "--format", "mbsdf", "-o", out)
    assert r.returncode == 1 and b"already exists" in r.stderr and out.read_bytes() == b"keep"
    assert sorted(os.listdir(tmp_path)) == ["x.mbsdf"]


def test_unrecognized_input_is_one_line(tmp_path):
    bad = tmp_path / "short.dat"
    bad.write_bytes(b"NVIDIA")
    r = cli("encode", bad)
    err = r.stderr.decode().strip()
    assert r.returncode == 1 and len(err.splitlines()) == 1 and "short.dat" in err and ".mbsdf" in err
    assert sorted(os.listdir(tmp_path)) == ["short.dat"]


def test_decode_all_writes_one_mbsdf_per_entry(work, tmp_path):
    from brdfz.archive import MainnetEntry

    raw = brdfz.open(str(work / "mn.brdfz")).brdfs()[0].raw
    lib = tmp_path / "lib.brdfz"
    brdfz.Archive([MainnetEntry(n, raw.layers, raw.dtype) for n in ("a", "b")]).save(str(lib))
    r = cli("decode", lib, "--all", "--format", "mbsdf", "-o", tmp_path / "out")
    assert r.returncode == 0, r.stderr.decode()
    assert sorted(os.listdir(tmp_path / "out")) == ["a.mbsdf", "b.mbsdf"]
    # the same network as mn.brdfz's entry: the same file, byte for byte
    assert (tmp_path / "out" / "a.mbsdf").read_bytes() == (work / "mn.mbsdf").read_bytes()
