"""brdfz convert --to mainnet through the real CLI: real latent encodes, real ONNX Runtime decodes."""

import subprocess
import sys

import numpy as np
import pytest

from brdfz.archive import LatentEntry, MainnetEntry, read_archive
from brdfz.bench.envmap import default_envmap
from brdfz.bench.render import LitSphere, ReferenceScorer
from brdfz.runtime.entry_table import decode_entry


def brdfz(*args, input=None):
    return subprocess.run([sys.executable, "-m", "brdfz.cli.main", *map(str, args)], input=input,
                          capture_output=True, timeout=900)


def ok(r):
    assert r.returncode == 0, r.stderr.decode()
    return r


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    """A library of one latent entry (a glossy GGX plastic, brdfz encode's defaults) and one
    mainnet entry (a Lambertian, encoded as a mainnet)."""
    from brdfz.corpus.analytic import materialize_analytic

    d = tmp_path_factory.mktemp("convert")
    materialize_analytic(str(d), names=["ggx-red-plastic", "lambert-terracotta"])
    ok(brdfz("encode", d / "ggx-red-plastic.binary", "-o", d / "lib.brdfz"))
    ok(brdfz("encode", d / "lambert-terracotta.binary", "--mode", "mainnet", "--no-refine", "--dtype", "float16",
             "--finetune-steps", "20", "-o", d / "mainnet.brdfz"))
    ok(brdfz("add", d / "lib.brdfz", d / "mainnet.brdfz"))
    return d / "lib.brdfz"


@pytest.fixture(scope="module")
def converted(lib):
    out = lib.parent / "converted.brdfz"
    r = ok(brdfz("convert", lib, "--to", "mainnet", "-o", out, "--finetune-steps", "300", "--json"))
    return out, r


def test_converts_the_latent_entry_into_a_mainnet_that_renders_like_it(lib, converted):
    out, r = converted
    before, after = read_archive(str(lib)), read_archive(str(out))
    assert [e.name for e in after.entries] == [e.name for e in before.entries]
    latent = before.get("ggx-red-plastic")
    assert isinstance(latent, LatentEntry)
    mn = after.get("ggx-red-plastic")
    assert isinstance(mn, MainnetEntry) and mn.dtype == "mixed8"
    src = mn.metadata["extra"]["converted_from"]
    assert src["kind"] == "latent" and src["model_id"] == bytes(latent.model_id).hex()
    assert np.allclose(src["z"], latent.z, rtol=1e-5, atol=1e-6)
    assert mn.metadata["encoder"]["name"] == "brdfz convert"
    # The mainnet's table against the latent's own decoded table, rendered as the bench does.
    target = decode_entry(latent, before)
    table = decode_entry(mn)
    psnr = ReferenceScorer(target, [LitSphere(default_envmap(), 64, 64)]).psnrs(table)[0]
    assert psnr > 40.0, psnr
    # f_r at the peak (theta_h bin 0, theta_d < 30 degrees) within 15% of the latent's
    peak_t, peak_m = np.nanmax(target.rgb[0, :30]), np.nanmax(table.rgb[0, :30])
    assert abs(peak_m / peak_t - 1) < 0.15, (peak_m, peak_t)
    rows = __import__("json").loads(r.stdout)
    assert [row["entry"] for row in rows] == ["ggx-red-plastic"]


def test_mainnet_entries_pass_through_unchanged(lib, converted):
    before = read_archive(str(lib)).get("lambert-terracotta")
    after = read_archive(str(converted[0])).get("lambert-terracotta")
    assert isinstance(after, MainnetEntry)
    assert after.quantized_bytes == before.quantized_bytes and after.metadata == before.metadata


def test_conversion_is_deterministic(lib, tmp_path):
    a, b = tmp_path / "a.brdfz", tmp_path / "b.brdfz"
    for out in (a, b):
        ok(brdfz("convert", lib, "--to", "mainnet", "-o", out, "--finetune-steps", "40", "-q"))
    assert a.read_bytes() == b.read_bytes()


def test_missing_library_is_a_one_line_error(tmp_path):
    r = brdfz("convert", tmp_path / "nope.brdfz", "--to", "mainnet", "-o", tmp_path / "out.brdfz")
    err = r.stderr.decode()
    assert r.returncode == 1 and "nope.brdfz" in err and len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err and not (tmp_path / "out.brdfz").exists()


def test_no_latent_entries_is_an_error(lib, tmp_path):
    only_mainnet = lib.parent / "mainnet.brdfz"
    r = brdfz("convert", only_mainnet, "--to", "mainnet", "-o", tmp_path / "out.brdfz")
    err = r.stderr.decode()
    assert r.returncode == 1 and "no latent entries" in err and "mainnet.brdfz" in err, err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "out.brdfz").exists()
    r = brdfz("convert", lib, "--to", "mainnet", "-e", "no-such-entry", "-o", tmp_path / "out.brdfz")
    assert r.returncode == 1 and "no-such-entry" in r.stderr.decode()


def test_never_overwrites_without_force(lib, tmp_path):
    copy = tmp_path / "lib.brdfz"
    copy.write_bytes(lib.read_bytes())
    existing = tmp_path / "existing.brdfz"
    existing.write_bytes(b"keep me")
    r = brdfz("convert", copy, "--to", "mainnet", "-o", existing, "--finetune-steps", "10", "--dtype", "float16")
    assert r.returncode == 1 and "-f" in r.stderr.decode() and existing.read_bytes() == b"keep me"
    # In place: the latent entries would be replaced, so that needs -f too.
    r = brdfz("convert", copy, "--to", "mainnet", "--finetune-steps", "10", "--dtype", "float16")
    assert r.returncode == 1 and "-f" in r.stderr.decode() and copy.read_bytes() == lib.read_bytes()
    ok(brdfz("convert", copy, "--to", "mainnet", "--finetune-steps", "10", "--dtype", "float16", "-f", "-q"))
    assert isinstance(read_archive(str(copy)).get("ggx-red-plastic"), MainnetEntry)
    ok(brdfz("convert", lib, "--to", "mainnet", "-o", existing, "--finetune-steps", "10", "--dtype", "float16", "-f", "-q"))
    assert isinstance(read_archive(str(existing)).get("ggx-red-plastic"), MainnetEntry)
