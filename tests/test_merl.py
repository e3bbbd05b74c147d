import os

import numpy as np
import pytest

from brdfz.brdf import MERL_SCALE, MerlTable, merl_bin_centres, merl_geometric_mask, merl_index
from brdfz.errors import FormatError
from brdfz.formats.merl import FILE_BYTES, merl_bytes, parse_merl, read_merl, write_merl


@pytest.fixture(scope="module")
def table():
    rng = np.random.default_rng(5)
    stored = rng.uniform(0, 3000, size=(90, 90, 180, 3))
    stored[~merl_geometric_mask()] = -1.0
    stored[3, 4, 5, 1] = -2.0  # a single missing channel marks the whole entry missing
    return MerlTable(stored, name="random")


def test_write_read_is_byte_exact(table, tmp_path):
    p = tmp_path / "t.binary"
    write_merl(table, str(p))
    data = p.read_bytes()
    assert len(data) == FILE_BYTES == 34_992_012
    assert np.frombuffer(data[:12], "<i4").tolist() == [90, 90, 180]
    back = read_merl(str(p))
    assert merl_bytes(back) == data
    assert np.array_equal(back.stored, table.stored)


def test_channel_major_layout_and_scales(table):
    data = merl_bytes(table)
    body = np.frombuffer(data, "<f8", offset=12)
    i, j, k = 10, 20, 30
    idx = k + 180 * (j + 90 * i)
    for c in range(3):
        assert body[c * 1_458_000 + idx] == table.stored[i, j, k, c]
    assert np.allclose(table.rgb[i, j, k], table.stored[i, j, k] * MERL_SCALE)


def test_missing_entries(table):
    assert not table.valid[3, 4, 5]
    assert np.all(np.isnan(table.rgb[3, 4, 5]))
    assert table.valid.sum() == merl_geometric_mask().sum() - 1


def test_from_rgb_round_trip():
    rgb = np.full((90, 90, 180, 3), 0.5)
    rgb[~merl_geometric_mask()] = np.nan
    t = MerlTable.from_rgb(rgb)
    assert np.all(t.stored[~merl_geometric_mask()] < 0)
    assert np.allclose(t.rgb[merl_geometric_mask()], 0.5)


def test_bin_centres_index_back_to_their_bin():
    th, td, pd = merl_bin_centres()
    i, _, _ = merl_index(th, np.zeros_like(th), np.zeros_like(th))
    assert np.array_equal(i, np.arange(90))
    _, j, _ = merl_index(np.zeros_like(td), td, np.zeros_like(td))
    assert np.array_equal(j, np.arange(90))
    _, _, k = merl_index(np.zeros_like(pd), np.zeros_like(pd), pd)
    assert np.array_equal(k, np.arange(180))
    _, _, k2 = merl_index(np.zeros_like(pd), np.zeros_like(pd), pd + np.pi)  # reciprocity fold
    assert np.array_equal(k2, np.arange(180))


@pytest.mark.parametrize("mutate,message", [
    (lambda d: d[:100], "truncated"),
    (lambda d: d[:8], "truncated"),
    (lambda d: d[:-8], "truncated"),
    (lambda d: d + b"\0" * 8, "trailing"),
    (lambda d: np.array([90, 90, 90], "<i4").tobytes() + d[12:], "dimensions"),
    (lambda d: np.array([-1, 90, 180], "<i4").tobytes() + d[12:], "dimensions"),
])
def test_rejects_malformed(table, mutate, message):
    with pytest.raises(FormatError, match=message):
        parse_merl(mutate(merl_bytes(table)), path="bad.binary")


def test_rejects_nan_and_inf(table):
    for bad in (np.nan, np.inf):
        data = bytearray(merl_bytes(table))
        data[12 + 8 * 1000: 12 + 8 * 1001] = np.array([bad], "<f8").tobytes()
        with pytest.raises(FormatError, match="NaN/inf") as e:
            parse_merl(bytes(data), path="x.binary")
        assert "x.binary" in str(e.value)


def test_write_refuses_to_overwrite(table, tmp_path):
    from brdfz.errors import OutputExistsError

    p = tmp_path / "t.binary"
    p.write_bytes(b"precious")
    with pytest.raises(OutputExistsError):
        write_merl(table, str(p))
    assert p.read_bytes() == b"precious"
    write_merl(table, str(p), force=True)
    assert p.stat().st_size == FILE_BYTES
    assert [f for f in os.listdir(tmp_path) if f.endswith(".tmp")] == []
