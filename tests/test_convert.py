"""brdfz convert --to mainnet through the real CLI: real latent encodes, real ONNX Runtime decodes.

The library is encoded at brdfz encode's defaults and converted at length: the fast tier checks
only the command's refusal of a missing library; --full runs the rest."""

import numpy as np
import pytest

from brdfz.archive import LatentEntry, MainnetEntry, read_archive
from brdfz.bench.envmap import default_envmap
from brdfz.bench.render import LitSphere, ReferenceScorer
from brdfz.runtime.entry_table import decode_entry
from helpers import analytic_files, brdfz as _brdfz, run_main


def brdfz(*args, input=None):
    """The entry point in a real process (its exit status and stderr)."""
    return _brdfz(*args, input=input, text=False)


def main(*args):
    """The entry point in this process (stdout and stderr as bytes, as ``brdfz`` gives them)."""
    return run_main(*args, text=False)


def ok(r):
    assert r.returncode == 0, r.stderr.decode()
    return r


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    """A library of one latent entry (a glossy GGX plastic, brdfz encode's defaults) and one
    mainnet entry (a Lambertian, encoded as a mainnet)."""
    d = tmp_path_factory.mktemp("convert")
    analytic_files(d, ["ggx-red-plastic", "lambert-terracotta"])
    ok(main("encode", d / "ggx-red-plastic.binary", "-o", d / "lib.brdfz"))
    ok(main("encode", d / "lambert-terracotta.binary", "--mode", "mainnet", "--no-refine", "--dtype", "float16",
            "--finetune-steps", "20", "-o", d / "mainnet.brdfz"))
    ok(main("add", d / "lib.brdfz", d / "mainnet.brdfz"))
    return d / "lib.brdfz"

@pytest.fixture(scope="module")
def converted(lib):
    out = lib.parent / "converted.brdfz"
    r = ok(main("convert", lib, "--to", "mainnet", "-o", out, "--finetune-steps", "300", "--json"))
    return out, r


@pytest.mark.slow  # brdfz encode's defaults, 300 steps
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


@pytest.mark.slow
def test_mainnet_entries_pass_through_unchanged(lib, converted):
    before = read_archive(str(lib)).get("lambert-terracotta")
    after = read_archive(str(converted[0])).get("lambert-terracotta")
    assert isinstance(after, MainnetEntry)
    assert after.quantized_bytes == before.quantized_bytes and after.metadata == before.metadata


@pytest.mark.slow
def test_conversion_is_deterministic(lib, tmp_path):
    a, b = tmp_path / "a.brdfz", tmp_path / "b.brdfz"
    for out in (a, b):  # two processes
        ok(brdfz("convert", lib, "--to", "mainnet", "-o", out, "--finetune-steps", "40", "-q"))
    assert a.read_bytes() == b.read_bytes()


def test_missing_library_is_a_one_line_error(tmp_path):
    r = brdfz("convert", tmp_path / "nope.brdfz", "--to", "mainnet", "-o", tmp_path / "out.brdfz")
    err = r.stderr.decode()
    assert r.returncode == 1 and "nope.brdfz" in err and len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err and not (tmp_path / "out.brdfz").exists()


@pytest.mark.slow
def test_no_latent_entries_is_an_error(lib, tmp_path):
    only_mainnet = lib.parent / "mainnet.brdfz"
    r = brdfz("convert", only_mainnet, "--to", "mainnet", "-o", tmp_path / "out.brdfz")
    err = r.stderr.decode()
    assert r.returncode == 1 and "no latent entries" in err and "mainnet.brdfz" in err, err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "out.brdfz").exists()
    r = brdfz("convert", lib, "--to", "mainnet", "-e", "no-such-entry", "-o", tmp_path / "out.brdfz")
    assert r.returncode == 1 and "no-such-entry" in r.stderr.decode()


@pytest.mark.slow
def test_never_overwrites_without_force(lib, tmp_path):
    copy = tmp_path / "lib.brdfz"
    copy.write_bytes(lib.read_bytes())
    existing = tmp_path / "existing.brdfz"
    existing.write_bytes(b"keep me")
    r = main("convert", copy, "--to", "mainnet", "-o", existing, "--finetune-steps", "10", "--dtype", "float16")
    assert r.returncode == 1 and "-f" in r.stderr.decode() and existing.read_bytes() == b"keep me"
    # In place: the latent entries would be replaced, so that needs -f too.
    r = main("convert", copy, "--to", "mainnet", "--finetune-steps", "10", "--dtype", "float16")
    assert r.returncode == 1 and "-f" in r.stderr.decode() and copy.read_bytes() == lib.read_bytes()
    ok(main("convert", copy, "--to", "mainnet", "--finetune-steps", "10", "--dtype", "float16", "-f", "-q"))
    assert isinstance(read_archive(str(copy)).get("ggx-red-plastic"), MainnetEntry)
    ok(main("convert", lib, "--to", "mainnet", "-o", existing, "--finetune-steps", "10", "--dtype", "float16", "-f", "-q"))
    assert isinstance(read_archive(str(existing)).get("ggx-red-plastic"), MainnetEntry)
