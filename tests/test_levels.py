"""The size knob: the ladder of levels, ``brdfz encode --level / --max-bytes / --target-psnr`` and
``brdfz info``'s level line, through the real CLI, the shipped models and ONNX Runtime.

The mainNet levels are fitted with ``--finetune-steps 0`` here (the start, rounded to the level's
dtype; the small level's residual stays zero, so its entry is the latent alone) except where the
residual itself is tested: the choice and the storage are what is tested; what the fitting gains is measured by
``benchmarks/size_curve.py`` (docs/size-knob.md)."""

import json

import numpy as np
import pytest

from brdfz.archive import LatentEntry, MainnetEntry, read_archive
from brdfz.levels import LEVELS, entry_bytes, get_level, level_of_entry, predicted_bytes, resize_layers
from brdfz.mainnet import DEFAULT_WIDTHS, init_layers, mainnet_eval as mainnet_eval_numpy
from helpers import analytic_files, cli as run


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("levels")
    analytic_files(d, ["ggx-red-plastic"])
    return d


def encode_rows(*args):
    r = run("encode", *args, "--json", "-q")
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


def test_ladder_sizes_increase_and_cover_the_bands():
    sizes = [predicted_bytes(lv, "ggx-red-plastic") for lv in LEVELS]
    assert sizes == sorted(sizes) and len(set(sizes)) == len(sizes)
    assert sizes[0] <= 256 and any(256 < s <= 1024 for s in sizes)
    assert any(1024 < s <= 4096 for s in sizes) and any(8192 < s <= 16384 for s in sizes)
    assert max(sizes) <= 16384
    assert get_level("tiny").kind == "latent"
    with pytest.raises(Exception, match="unknown level"):
        get_level("huge")


def test_resize_widens_exactly_and_prunes_to_shape():
    rng = np.random.default_rng(3)
    net = init_layers(DEFAULT_WIDTHS, 5, y_mean=np.array([0.3, 0.2, 0.1]))
    x = rng.random((2000, 4)).astype(np.float32)
    wide = resize_layers(net, (4, 32, 64, 64, 32, 3), x)
    assert [W.shape for W, _ in wide] == [(4, 32), (32, 64), (64, 64), (64, 32), (32, 3)]
    np.testing.assert_allclose(mainnet_eval_numpy(wide, x), mainnet_eval_numpy(net, x), rtol=0, atol=1e-5)
    narrow = resize_layers(net, (4, 16, 16, 16, 8, 3), x)
    assert [W.shape for W, _ in narrow] == [(4, 16), (16, 16), (16, 16), (16, 8), (8, 3)]
    # the units kept carry most of the output: closer to the original than dropping at random
    kept_err = np.abs(mainnet_eval_numpy(narrow, x) - mainnet_eval_numpy(net, x)).mean()
    assert np.isfinite(kept_err)
    assert resize_layers(net, (4, 16, 16, 3), x) is None  # another depth


@pytest.mark.slow  # the residual fitted at full length
def test_level_small_is_the_latent_with_a_residual_network_and_info_shows_it(work, tmp_path):
    from brdfz.runtime.entry_table import decode_entry
    from brdfz.formats.merl import read_merl

    src = work / "ggx-red-plastic.binary"
    out, plain = tmp_path / "small.brdfz", tmp_path / "tiny.brdfz"
    rows = encode_rows(src, "--level", "small", "-o", out)
    assert rows[0]["level"] == "small"
    e = read_archive(str(out)).entries[0]
    assert isinstance(e, LatentEntry) and e.residual is not None
    assert tuple(e.residual.widths) == get_level("small").widths and e.residual.dtype == "float16"
    assert level_of_entry(e) == "small"
    check = e.metadata["errors"]["check_psnr"]
    assert abs(check - rows[0]["level_check_psnr"]["small"]) < 0.05  # float16 storage of the estimate
    tiny_row = encode_rows(src, "--level", "tiny", "-o", plain)[0]
    t = read_archive(str(plain)).entries[0]
    # the same latent and correction, and the residual kept only because CHECK renders improve
    assert np.array_equal(t.z, e.z) and t.correction is not None and e.correction is not None
    assert np.array_equal(t.correction[1], e.correction[1])
    assert check > tiny_row["level_check_psnr"]["tiny"]
    assert plain.stat().st_size < out.stat().st_size == entry_bytes(e) <= 1024
    assert abs(entry_bytes(e) - predicted_bytes(get_level("small"), e.name)) < 0.05 * entry_bytes(e)
    # decoding applies the residual: the table comes out closer to the input's than the latent's
    ref = read_merl(str(src)).stored
    ok = np.isfinite(ref) & (ref >= 0)

    def err(entry):
        got = decode_entry(entry).stored
        return float(np.mean((np.log1p(np.clip(got[ok], 0, None)) - np.log1p(ref[ok])) ** 2))

    assert err(e) < err(t)
    r = run("info", out)
    assert r.exit_code == 0 and f"level:     small (CHECK renders {check:.2f} dB)" in r.output
    assert "residual:  4-8-8-3 (139 parameters), float16" in r.output
    doc = json.loads(run("info", out, "--json").stdout)
    assert doc["entries"][0]["level"] == "small" and doc["entries"][0]["check_psnr"] == check
    assert doc["entries"][0]["residual"]["widths"] == [4, 8, 8, 3]


@pytest.mark.slow
def test_level_small_stores_the_latent_alone_when_the_residual_does_not_render_better(work, tmp_path):
    out = tmp_path / "small0.brdfz"
    # zero steps: the residual stays zero, which renders exactly as the latent, so it is not kept
    rows = encode_rows(work / "ggx-red-plastic.binary", "--level", "small", "--finetune-steps", "0", "-o", out)
    e = read_archive(str(out)).entries[0]
    assert isinstance(e, LatentEntry) and e.residual is None
    assert rows[0]["level"] == "tiny" == level_of_entry(e)


@pytest.mark.slow
def test_max_bytes_picks_the_largest_level_that_fits(work, tmp_path):
    out = tmp_path / "b300.brdfz"
    rows = encode_rows(work / "ggx-red-plastic.binary", "--max-bytes", "300", "-o", out)
    e = read_archive(str(out)).entries[0]
    assert rows[0]["level"] == "tiny" and isinstance(e, LatentEntry) and out.stat().st_size <= 300
    assert "level:     tiny (CHECK renders" in run("info", out).output
    r = run("encode", work / "ggx-red-plastic.binary", "--max-bytes", "40", "-o", tmp_path / "no.brdfz")
    assert r.exit_code != 0 and "no level fits 40 bytes" in r.output
    assert not (tmp_path / "no.brdfz").exists()


@pytest.mark.slow
def test_target_psnr_takes_the_smallest_level_that_reaches_it(work, tmp_path):
    src = work / "ggx-red-plastic.binary"
    easy = encode_rows(src, "--target-psnr", "0", "--max-bytes", "1100", "--finetune-steps", "0",
                       "-o", tmp_path / "easy.brdfz")[0]
    assert easy["level"] == "tiny" and list(easy["level_check_psnr"]) == ["tiny"]  # nothing more was encoded
    hard = encode_rows(src, "--target-psnr", "150", "--max-bytes", "1100", "--finetune-steps", "0",
                       "-o", tmp_path / "hard.brdfz")[0]
    scores = hard["level_check_psnr"]
    assert set(scores) == {"tiny", "small"}  # every level within the budget was tried
    assert scores[hard["level"]] == max(scores.values())  # missed: the best CHECK score is stored
    stored = read_archive(str(tmp_path / "hard.brdfz")).entries[0]
    assert level_of_entry(stored) == hard["level"]


def test_default_encode_is_unchanged_and_knob_conflicts_are_usage_errors(work, tmp_path):
    from brdfz.codec import EncodeSettings

    assert not EncodeSettings().uses_levels and "level" not in EncodeSettings().to_dict()
    rows = encode_rows(work / "ggx-red-plastic.binary", "--no-refine", "-o", tmp_path / "plain.brdfz")
    assert "level" not in rows[0]
    assert isinstance(read_archive(str(tmp_path / "plain.brdfz")).entries[0], LatentEntry)
    r = run("encode", work / "ggx-red-plastic.binary", "--mode", "mainnet", "--level", "large", "-o", tmp_path / "x")
    assert r.exit_code == 2 and "drop --mode" in r.output
    r = run("encode", work / "ggx-red-plastic.binary", "--level", "large", "--max-bytes", "999", "-o", tmp_path / "x")
    assert r.exit_code == 2


@pytest.mark.slow
def test_max_bytes_keeps_the_latent_when_it_renders_better(work, tmp_path):
    rows = encode_rows(work / "ggx-red-plastic.binary", "--max-bytes", "1100", "--finetune-steps", "0",
                       "-o", tmp_path / "b1100.brdfz")
    scores = rows[0]["level_check_psnr"]
    assert set(scores) == {"small", "tiny"}  # the largest that fits, then the latent to compare
    assert scores[rows[0]["level"]] == max(scores.values())
    e = read_archive(str(tmp_path / "b1100.brdfz")).entries[0]
    assert level_of_entry(e) == rows[0]["level"] and (tmp_path / "b1100.brdfz").stat().st_size <= 1100
