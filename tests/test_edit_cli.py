"""brdfz mix / edit / near and the energy line of brdfz info, through the real CLI and the shipped model.

The materials are embedded analytic ones, materialized as MERL tables and encoded by the default
model's encoder (the paper's released model, which ships 21 trait directions); see edit_data.py.
"""

import json

import numpy as np
import pytest

from brdfz.archive import Archive, LatentEntry, MainnetEntry, read_archive, write_archive
from helpers import REPO, analytic_files, brdfz, cli as run, one_line_error, run_main

MATERIALS = ["lambert-white", "ggx-red-plastic", "beckmann-gray-rough"]
# brdfz: the entry point in a subprocess (exit status and stderr exactly as users see them);
# run_main: the same entry point in this process (the same exit status and stderr).


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    from edit_data import encode_analytic

    d = tmp_path_factory.mktemp("edit")
    encode_analytic(d, MATERIALS)
    r = run("add", d / "lib.brdfz", *[d / f"{m}.brdfz" for m in MATERIALS])
    assert r.exit_code == 0, r.output
    return d


def z_of(path, name=None):
    arc = read_archive(str(path))
    e = arc[name] if name else arc.latents()[0]
    return np.asarray(e.z, np.float64)


def space_and_entry(path):
    from brdfz.edit.space import space_for_entry

    arc = read_archive(str(path))
    e = arc.latents()[0]
    return space_for_entry(e, arc), e


# ---------------------------------------------------------------------------------------- mix


def test_mix_interpolates_latents_and_its_albedo_moves_between_the_endpoints(work):
    a, b = work / "lambert-white.brdfz", work / "beckmann-gray-rough.brdfz"
    albedo = []
    for t in (0.0, 0.25, 0.5, 0.75, 1.0):
        out = work / f"mix-{t}.brdfz"
        r = run("mix", a, b, "-t", t, "-o", out, "--json")
        assert r.exit_code == 0, r.output
        doc = json.loads(r.output)
        np.testing.assert_allclose(z_of(out), (1 - t) * z_of(a) + t * z_of(b), atol=1e-6)
        assert doc["weights"] == [1 - t, t]
        albedo.append(doc["albedo_max"])
    # The white Lambertian is far brighter than the grey rough one: the blend darkens on the way.
    assert albedo[0] > albedo[-1]
    assert all(x >= y - 1e-3 for x, y in zip(albedo, albedo[1:])), albedo
    entry = read_archive(str(work / "mix-0.5.brdfz"))["mix"]
    assert entry.metadata["extra"]["mix"] == {"inputs": ["lambert-white", "beckmann-gray-rough"],
                                              "weights": [0.5, 0.5]}


def test_mix_along_the_geodesic_halves_the_path_in_the_decoders_output(work):
    """--path geodesic: the midpoint is as far (in the decoder's output at the albedo directions)
    from each end, which the straight line's midpoint is not, and the path is recorded."""
    from brdfz.edit.geodesic import probe_directions

    a, b = work / "lambert-white.brdfz", work / "ggx-red-plastic.brdfz"
    geo, line = work / "geo.brdfz", work / "line.brdfz"
    assert run("mix", a, b, "-t", 0.5, "--path", "geodesic", "-o", geo).exit_code == 0
    assert run("mix", a, b, "-t", 0.5, "-o", line).exit_code == 0
    space, _ = space_and_entry(a)
    th, td, pd = probe_directions()

    def F(z):
        return np.asarray(space._mapped(np.asarray(z, np.float32), th, td, pd), np.float64)

    def balance(z):  # |d(A, mid) - d(mid, B)| / d(A, B), distances in the decoder's output
        da, db = np.linalg.norm(F(z) - F(z_of(a))), np.linalg.norm(F(z_of(b)) - F(z))
        return abs(da - db) / np.linalg.norm(F(z_of(b)) - F(z_of(a)))

    assert balance(z_of(geo)) < 0.5 * balance(z_of(line)), (balance(z_of(geo)), balance(z_of(line)))
    assert read_archive(str(geo))["mix"].metadata["extra"]["mix"]["path"] == "geodesic"
    one_line_error(run_main("mix", a, b, work / "beckmann-gray-rough.brdfz", "--path", "geodesic", "-o", work / "g3.brdfz"),
                   "two inputs")
    one_line_error(run_main("mix", a, b, "-t", "1.5", "--path", "geodesic", "-o", work / "g3.brdfz"), "t in [0, 1]")
    assert not (work / "g3.brdfz").exists()


@pytest.mark.slow
def test_mix_along_the_appearance_path_is_halfway_in_brightness(work):
    """--path appearance: its steps are equal in brightness (the mean luminance of the directional
    albedo is a coordinate of its metric), so t = 0.5 is halfway between the ends' brightness (the
    line's midpoint is not: 0.274 between 0.646 and 0.146, a quarter of the range off)."""
    from brdfz.edit.albedo import directional_albedo

    a, b = work / "lambert-white.brdfz", work / "ggx-red-plastic.brdfz"
    mid = work / "appearance.brdfz"
    r = run("mix", a, b, "-t", 0.5, "--path", "appearance", "-o", mid, "--json")
    assert r.exit_code == 0, r.output
    space, _ = space_and_entry(a)

    def bright(path):
        return directional_albedo(space.entry_brdf(read_archive(str(path)).latents()[0])).mean_luminance

    ba, bb, bm = bright(a), bright(b), bright(mid)
    assert abs(bm - 0.5 * (ba + bb)) < 0.1 * abs(ba - bb), (ba, bm, bb)
    assert read_archive(str(mid))["mix"].metadata["extra"]["mix"]["path"] == "appearance"
    one_line_error(run_main("mix", a, b, work / "beckmann-gray-rough.brdfz", "--path", "appearance",
                         "-o", work / "a3.brdfz"), "an appearance blend takes two inputs")
    one_line_error(run_main("mix", a, b, "-t", "-0.2", "--path", "appearance", "-o", work / "a3.brdfz"), "t in [0, 1]")
    assert not (work / "a3.brdfz").exists()


def test_mix_of_three_entries_of_a_library_with_weights(work):
    lib = work / "lib.brdfz"
    out = work / "mix3.brdfz"
    r = run("mix", *[f"{lib}::{m}" for m in MATERIALS], "-w", "1,1,2", "-o", out, "--name", "blend")
    assert r.exit_code == 0, r.output
    expect = 0.25 * z_of(lib, MATERIALS[0]) + 0.25 * z_of(lib, MATERIALS[1]) + 0.5 * z_of(lib, MATERIALS[2])
    np.testing.assert_allclose(z_of(out, "blend"), expect, atol=1e-6)
    assert "max directional albedo" in r.output


def test_mix_refuses_mainnet_entries_and_other_models(work):
    from brdfz.mainnet import random_layers

    mn = work / "mainnet.brdfz"
    write_archive(Archive([MainnetEntry("net", random_layers(seed=3), "float16")]), str(mn), force=True)
    one_line_error(run_main("mix", work / "lambert-white.brdfz", mn, "-o", work / "x.brdfz"),
                   "mainnet entry", "not a latent")
    z = z_of(work / "lambert-white.brdfz").astype(np.float32)
    other = work / "other-model.brdfz"
    write_archive(Archive([LatentEntry("alien", z, bytes(range(32)), "some-other-model")]), str(other), force=True)
    one_line_error(run_main("mix", work / "lambert-white.brdfz", other, "-o", work / "x.brdfz"),
                   "different models")
    assert not (work / "x.brdfz").exists()


def test_mix_input_errors(work):
    one_line_error(brdfz("mix", work / "lib.brdfz", work / "lambert-white.brdfz", "-o", work / "y.brdfz"),
                   "3 BRDF entries", "::NAME")
    one_line_error(brdfz("mix", f"{work / 'lib.brdfz'}::nope", work / "lambert-white.brdfz", "-o", work / "y.brdfz"),
                   "no entry 'nope'")
    one_line_error(brdfz("mix", work / "lambert-white.brdfz", work / "ggx-red-plastic.brdfz", "-w", "1,x",
                         "-o", work / "y.brdfz"), "--weights")
    (work / "exists.brdfz").write_bytes(b"keep")
    one_line_error(brdfz("mix", work / "lambert-white.brdfz", work / "ggx-red-plastic.brdfz",
                         "-o", work / "exists.brdfz"), "already exists")
    assert (work / "exists.brdfz").read_bytes() == b"keep"


# --------------------------------------------------------------------------------------- edit


def test_list_traits_of_the_default_model():
    r = run("edit", "--list-traits", "--json")
    doc = json.loads(r.output)
    assert len(doc["traits"]) == 21 and {"bright", "glossy", "metallic", "rough"} <= set(doc["traits"])
    assert doc["source"]


def test_bright_raises_the_measured_albedo(work):
    from brdfz.edit.measure import albedo

    src, out = work / "beckmann-gray-rough.brdfz", work / "brighter.brdfz"
    r = run("edit", src, "--trait", "bright=+0.5", "-o", out)
    assert r.exit_code == 0, r.output
    s0, e0 = space_and_entry(src)
    s1, e1 = space_and_entry(out)
    assert albedo(s1.entry_brdf(e1)) > 1.1 * albedo(s0.entry_brdf(e0))
    assert e1.metadata["extra"]["trait_edits"] == [["bright", 0.5]]
    np.testing.assert_allclose(e1.z, e0.z + 0.5 * s0.traits["bright"], atol=1e-6)


def test_glossy_narrows_the_specular_lobe(work):
    from brdfz.edit.measure import lobe_width

    src, out = work / "ggx-red-plastic.brdfz", work / "glossier.brdfz"
    r = run("edit", src, "--trait", "glossy=+0.5", "-o", out)
    assert r.exit_code == 0, r.output
    s0, e0 = space_and_entry(src)
    s1, e1 = space_and_entry(out)
    assert lobe_width(s1.entry_brdf(e1)) < 0.9 * lobe_width(s0.entry_brdf(e0))


def test_an_edit_that_creates_energy_is_warned_about(work):
    out = work / "too-bright.brdfz"
    r = brdfz("edit", work / "lambert-white.brdfz", "--trait", "bright=+3", "-o", out)
    assert r.returncode == 0, r.stderr
    assert "brdfz: warning:" in r.stderr and "reflects more energy than it receives" in r.stderr
    info = json.loads(run("info", out, "--json").output)
    assert info["entries"][0]["albedo_max"] > 1
    assert "> 1: reflects more than it receives" in run("info", out).output


def test_edit_errors(work):
    src = work / "ggx-red-plastic.brdfz"
    one_line_error(run_main("edit", src, "--trait", "glossy", "-o", work / "e.brdfz"), "NAME=AMOUNT")
    one_line_error(run_main("edit", src, "--trait", "shiny=1", "-o", work / "e.brdfz"), "no trait 'shiny'")
    one_line_error(run_main("edit", src, "--trait", "glossy=lots", "-o", work / "e.brdfz"), "not a number")
    assert not (work / "e.brdfz").exists()


def _model_without_traits(folder):
    """A model folder of its own: the released model's graphs under another identity (a second
    doc_string field in the decoder's protobuf changes its bytes, not its graph), with no traits."""
    import hashlib
    import os
    import shutil

    shutil.copytree(os.path.join(REPO, "brdfz", "models", "npbrdf"), folder)
    decoder = folder / "decoder.onnx"
    data = decoder.read_bytes() + b"\x32\x09no traits"
    decoder.write_bytes(data)
    manifest = json.loads((folder / "model.json").read_text())
    del manifest["traits"]
    manifest["name"] = "no-traits"
    manifest["decoder_sha256"] = manifest["mainnet"]["decoder_sha256"] = hashlib.sha256(data).hexdigest()
    (folder / "model.json").write_text(json.dumps(manifest))
    return folder


def test_a_model_without_traits_says_so(work):
    """Traits belong to the model they were made for: a model folder without them says so."""
    model = _model_without_traits(work / "no-traits-model")
    analytic_files(work, ["ggx-red-plastic"])
    out = work / "no-traits.brdfz"
    r = run_main("encode", work / "ggx-red-plastic.binary", "--model", model, "--embed-model", "--no-refine",
              "--no-correction", "-o", out, "-q")
    assert r.returncode == 0, r.stderr
    one_line_error(run_main("edit", out, "--trait", "glossy=0.5", "-o", work / "no-traits-edit.brdfz"),
                   "has no trait directions")
    one_line_error(run_main("edit", out, "--list-traits"), "has no trait directions")
    assert not (work / "no-traits-edit.brdfz").exists()


# --------------------------------------------------------------------------------------- near


def test_near_orders_by_latent_distance_and_renders(work):
    lib = work / "lib.brdfz"
    arc = read_archive(str(lib))
    twin = LatentEntry("twin-of-red", arc["ggx-red-plastic"].z, arc["ggx-red-plastic"].model_hash,
                       arc["ggx-red-plastic"].model_name)
    from brdfz.mainnet import random_layers

    big = Archive(list(arc.entries) + [twin, MainnetEntry("net", random_layers(seed=1), "float16")])
    write_archive(big, str(work / "big.brdfz"), force=True)
    r = run("near", work / "ggx-red-plastic.brdfz", work / "big.brdfz", "-k", "3", "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    names = [n["name"] for n in doc["neighbours"]]
    # the query itself (same name, same latent) is left out; its twin is at distance 0, renders the same
    assert names[0] == "twin-of-red" and "ggx-red-plastic" not in names and len(names) == 3
    assert doc["neighbours"][0]["latent_distance"] == 0 and doc["neighbours"][0]["identical_rendering"]
    d = [n["latent_distance"] for n in doc["neighbours"]]
    assert d == sorted(d)
    z = z_of(work / "ggx-red-plastic.brdfz")
    for n in doc["neighbours"][1:]:
        assert abs(n["latent_distance"] - np.linalg.norm(z_of(lib, n["name"]) - z)) < 1e-4
        assert 0 < n["render_psnr_db"] < 80
    assert doc["skipped"] == [{"name": "net", "why": "mainnet entry (no latent)"}]
    text = run("near", work / "ggx-red-plastic.brdfz", work / "big.brdfz").output
    assert "twin-of-red" in text and "skipped 1" in text


# --------------------------------------------------------------------------------------- info


def test_info_reports_the_directional_albedo(work):
    from brdfz.render.energy import grazing_albedo

    path = work / "ggx-red-plastic.brdfz"
    doc = json.loads(run("info", path, "--json").output)
    e = doc["entries"][0]
    s, entry = space_and_entry(path)
    # the encoder's energy check: from the normal down to 89.9 degrees
    assert abs(e["albedo_max"] - grazing_albedo(s.entry_brdf(entry)).max) < 1e-3
    assert 0 < e["albedo_max"] < 1
    assert "energy:    max directional albedo" in run("info", path).output
    # no model for the entry: info still works and says why there is no number
    alien = work / "alien.brdfz"
    write_archive(Archive([LatentEntry("alien", entry.z, bytes(32), "nowhere-model")]), str(alien), force=True)
    r = run("info", alien, "--json")
    assert r.exit_code == 0
    e = json.loads(r.output)["entries"][0]
    assert e["albedo_max"] is None and "nowhere-model" in e["albedo_unavailable"]
    # an embedded model ONNX Runtime cannot load: still described, the energy says why it is missing
    from brdfz.archive import ModelEntry
    from brdfz.mainnet import random_layers

    fake = ModelEntry("fake", b"not an onnx graph" * 4)
    broken = work / "broken.brdfz"
    write_archive(Archive([fake, LatentEntry("z", entry.z, fake.sha256, "fake"),
                           MainnetEntry("net", random_layers(seed=2), "float16")]), str(broken), force=True)
    r = run("info", broken, "--json")
    assert r.exit_code == 0, r.output
    es = {x["name"]: x for x in json.loads(r.output)["entries"]}
    assert es["z"]["albedo_max"] is None and "cannot evaluate the model" in es["z"]["albedo_unavailable"]
    assert es["net"]["albedo_max"] > 0 and "albedo_max" not in es["fake"]


def test_mix_and_edit_keep_how_entries_decode(work):
    """Correction blocks (gain/offset, the mean-cosine form of RGL inputs) travel with the latents."""
    from brdfz.archive.correction import correction_block, entry_decoding
    from brdfz.edit.mix import edit_entry, mix_entries

    s, a = space_and_entry(work / "lambert-white.brdfz")
    _, b = space_and_entry(work / "beckmann-gray-rough.brdfz")
    gain = np.array([0.1, 0.0, -0.1, 0.0, 0.0, 0.0], np.float32)
    ra = LatentEntry("ra", a.z, a.model_hash, a.model_name, correction=correction_block(gain, True))
    rb = LatentEntry("rb", b.z, b.model_hash, b.model_name, correction=correction_block(None, True))
    m = mix_entries([ra, rb], [0.5, 0.5])
    corr, mean_cos = entry_decoding(m)
    assert mean_cos and np.allclose(corr, 0.5 * gain, atol=1e-3)
    plain = mix_entries([ra, b], [0.5, 0.5])  # only one input in the mean-cosine form: dropped
    assert not entry_decoding(plain)[1]
    e = edit_entry(ra, s, [("bright", 0.2)])
    assert entry_decoding(e)[1] and np.allclose(entry_decoding(e)[0], gain, atol=1e-3)
    # the point evaluation applies them as decoding does: gain per channel, division by the mean cosine
    th, td, pd = np.array([0.3]), np.array([0.4]), np.array([1.0])
    f_plain = s.brdf(ra.z)(th, td, pd)
    ci = np.cos(0.3) * np.cos(0.4) - np.sin(0.3) * np.sin(0.4) * np.cos(1.0)
    co = np.cos(0.3) * np.cos(0.4) + np.sin(0.3) * np.sin(0.4) * np.cos(1.0)
    expect = f_plain / (0.5 * (ci + co)) * np.exp(gain[:3].astype(np.float64))
    np.testing.assert_allclose(s.entry_brdf(ra)(th, td, pd), expect, rtol=2e-3)


def test_edit_of_a_self_contained_archive_keeps_the_model_and_finds_its_traits(work):
    """The embedded decoder is the released model's: its traits are that model's, found by identity."""
    from brdfz.archive import ModelEntry
    from brdfz.runtime.embedded import embedded_metadata
    from brdfz.runtime.model import NPRuntime

    rt = NPRuntime()
    e = read_archive(str(work / "ggx-red-plastic.brdfz")).latents()[0]
    src = work / "self-contained.brdfz"
    write_archive(Archive([e, ModelEntry("decoder", rt.decoder_bytes, embedded_metadata(rt))]), str(src), force=True)
    assert "bright" in run("edit", "--list-traits", src).output.splitlines()
    out = work / "self-contained-edit.brdfz"
    r = run("edit", src, "--trait", "bright=0.3", "-o", out)
    assert r.exit_code == 0, r.output
    arc = read_archive(str(out))
    assert arc.is_self_contained() and len(arc.models()) == 1
    np.testing.assert_allclose(arc.latents()[0].z, e.z + 0.3 * rt.traits["bright"], atol=2e-3)
