"""Sample lists (CSV / NPZ / JSON) in, ``brdfz plan`` out, and the sparse encoder between them."""

import json
import os

import numpy as np
import pytest

from brdfz.errors import FormatError
from brdfz.formats.samples import read_samples
from helpers import brdfz, run_main

HEADER = "theta_i,phi_i,theta_o,phi_o,r,g,b\n"
GOOD = "30,0,40,180,0.2,0.3,0.4\n"

# (file name, content, what the one error line must name)
BAD_FILES = [
    ("missing.csv", "theta_i,phi_i,theta_o,r,g,b\n10,0,20,0.1,0.1,0.1\n", "line 1: missing column phi_o"),
    ("missing_rgb.csv", "theta_i,phi_i,theta_o,phi_o\n10,0,20,180\n", "line 1: missing columns r, g, b"),
    ("text.csv", HEADER + GOOD + "30,0,20,abc,0.1,0.1,0.1\n", "line 3, column phi_o: 'abc' is not a number"),
    ("nan.csv", HEADER + "# a comment\n" + "10,0,20,180,0.1,nan,0.1\n", "line 3, column g: nan is not a finite"),
    ("inf.csv", HEADER + GOOD + GOOD.replace("0.4", "inf"), "line 3, column b: inf is not a finite"),
    ("negative.csv", HEADER + "-5,0,20,180,0.1,0.1,0.1\n", "line 2: theta_i = -5 is out of range"),
    ("horizon.csv", HEADER + GOOD + "10,0,95,180,0.1,0.1,0.1\n", "line 3: theta_o = 95 degrees: the direction is"),
    ("radians.csv", "theta_i_rad,phi_i,theta_o_rad,phi_o,r,g,b\n0.5,0,1.6,180,1,1,1\n",
     "line 2: theta_o_rad = 1.6 radians: the direction is at or below the horizon"),
    ("short.csv", HEADER + "10,0,20,180,0.1,0.1\n", "line 2: 6 values, but the header (line 1) has 7"),
    ("unit.csv", "wi_x,wi_y,wi_z,wo_x,wo_y,wo_z,r,g,b\n0,0,1,0.5,0,0.5,1,1,1\n",
     "line 2: wo = (0.5, 0, 0.5) has length 0.707107, not 1"),
    ("below.csv", "wi_x,wi_y,wi_z,wo_x,wo_y,wo_z,r,g,b\n0,0,1,0.6,0,-0.8,1,1,1\n", "line 2: wo_z = -0.8"),
    ("negative_fr.csv", HEADER + "10,0,20,180,0.1,-0.1,0.1\n", "line 2: g = -0.1: f_r cannot be negative"),
    ("duplicate.csv", HEADER + GOOD + "10,0,20,180,0.1,0.1,0.1\n" + "20,90,10,270,0.1,0.1,0.1\n",
     "line 4: the same direction pair as line 3"),
    ("both.csv", "theta_i,phi_i,theta_o,phi_o,wi_x,wi_y,wi_z,wo_x,wo_y,wo_z,r,g,b\n", "use one form"),
    ("empty.csv", HEADER, "no samples"),
    ("nothing.csv", "", "empty sample list"),
    ("row.json", json.dumps([{"theta_i": 10, "phi_i": 0, "theta_o": 20, "phi_o": 180, "r": 1, "g": 1, "b": 1},
                             {"theta_i": 10, "phi_i": 0, "theta_o": 20, "r": 1, "g": 1, "b": 1}]),
     "row 2: missing phi_o"),
    ("text.json", json.dumps({"samples": [{"theta_i": 10, "phi_i": 0, "theta_o": 20, "phi_o": 1,
                                           "r": 1, "g": "x", "b": 1}]}), "row 1, column g: 'x' is not a number"),
]


@pytest.mark.parametrize("name,content,message", BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_a_bad_sample_list_is_one_line_naming_the_file_and_row(tmp_path, name, content, message):
    path = tmp_path / name
    path.write_text(content)
    out = tmp_path / "out.brdfz"
    r = run_main("encode", path, "-o", out)
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"brdfz: error: {path}: "), r.stderr
    assert message in lines[0], lines[0]
    assert not out.exists() and os.listdir(tmp_path) == [name]  # no output, no temporary file


def test_npz_errors_name_the_row(tmp_path):
    p = tmp_path / "bad.npz"
    np.savez(p, theta_i=[10.0, 20.0], phi_i=[0, 0], theta_o=[20, 20], phi_o=[0, np.inf], r=[1, 1], g=[1, 1], b=[1, 1])
    with pytest.raises(FormatError, match=r"bad\.npz: row 2, column phi_o: inf is not a finite number"):
        read_samples(str(p))
    np.savez(p, wi=np.array([[0, 0, 1.0]]), wo=np.array([[0.6, 0, 0.8]]), rgb=np.array([[1, 2, 3.0]]), extra=[7])
    obs = read_samples(str(p))
    assert len(obs) == 1 and obs.rgb.tolist() == [[1, 2, 3]]


def test_the_three_forms_give_the_same_observations(tmp_path):
    rows = [(30.0, 0.0, 40.0, 180.0), (10.0, 45.0, 60.0, 100.0), (5.0, 0.0, 5.0, 90.0)]
    rgb = [(0.1, 0.2, 0.3), (1.0, 2.0, 3.0), (0.0, 0.5, 4.0)]
    csv = tmp_path / "s.csv"
    csv.write_text("# measured\nTheta_I, phi_i ,theta_o,phi_o,r,g,b,notes\n"
                   + "".join(f"{a},{b},{c},{d},{r},{g},{bl},x\n" for (a, b, c, d), (r, g, bl) in zip(rows, rgb)))
    rad = tmp_path / "rad.csv"
    rad.write_text("theta_i_rad,phi_i_rad,theta_o_rad,phi_o_deg,r,g,b\n"
                   + "".join(f"{float(np.radians(a))!r},{float(np.radians(b))!r},{float(np.radians(c))!r},{d},{r},{g},{bl}\n"
                             for (a, b, c, d), (r, g, bl) in zip(rows, rgb)))
    js = tmp_path / "s.json"
    js.write_text(json.dumps([dict(zip(("theta_i", "phi_i", "theta_o", "phi_o", "r", "g", "b"), a + c))
                              for a, c in zip(rows, rgb)]))
    from brdfz.formats.samples import angles_to_vectors

    wi, wo = angles_to_vectors(*np.radians(np.array(rows)).T)
    npz = tmp_path / "s.npz"
    np.savez(npz, wi=wi, wo=wo, rgb=np.array(rgb))
    ref = read_samples(str(csv))
    assert ref.source_format == "samples" and ref.name == "s" and len(ref) == 3
    for p in (rad, js, npz):
        o = read_samples(str(p))
        for a in ("theta_h", "theta_d", "phi_d", "rgb"):
            np.testing.assert_allclose(getattr(o, a), getattr(ref, a), atol=1e-9)


def test_plan_is_deterministic_and_nested(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert run_main("plan", "20", "-o", a).returncode == 0
    assert run_main("plan", "20", "-o", b).returncode == 0
    assert a.read_bytes() == b.read_bytes()
    r = run_main("plan", "50")  # stdout
    assert r.returncode == 0 and r.stdout.startswith(a.read_text())
    lines = a.read_text().splitlines()
    assert lines[0] == "theta_i,phi_i,theta_o,phi_o" and len(lines) == 21
    v = run_main("plan", "20", "--vectors")
    assert v.stdout.splitlines()[0] == "wi_x,wi_y,wi_z,wo_x,wo_y,wo_z"
    # both forms are the same directions, and valid input once measured (no duplicates, above the horizon)
    for text, nm in ((a.read_text(), "p.csv"), (v.stdout, "v.csv")):
        head, *body = text.splitlines()
        (tmp_path / nm).write_text("\n".join([head + ",r,g,b"] + [row + ",0.1,0.1,0.1" for row in body]) + "\n")
    pa, pv = read_samples(str(tmp_path / "p.csv")), read_samples(str(tmp_path / "v.csv"))
    np.testing.assert_allclose(pa.theta_h, pv.theta_h, atol=1e-5)
    np.testing.assert_allclose(pa.theta_d, pv.theta_d, atol=1e-5)
    assert run_main("plan", "20", "-o", a).returncode == 1  # exists: -f to overwrite
    assert run_main("plan", "0").returncode == 1
    assert run_main("plan", "100000").returncode == 1


def _measure(plan_text: str, fn) -> str:
    """The plan with r, g, b columns of ``fn`` at its directions, as a user would write it."""
    from brdfz.formats.samples import angles_to_vectors
    from brdfz.geometry import dirs_to_rusinkiewicz

    head, *body = plan_text.strip().splitlines()
    rows = np.array([[float(v) for v in line.split(",")] for line in body])
    wi, wo = angles_to_vectors(*np.radians(rows).T)
    rgb = fn(*dirs_to_rusinkiewicz(wi, wo))
    return "\n".join([head + ",r,g,b"] + [f"{line},{c[0]:.6g},{c[1]:.6g},{c[2]:.6g}" for line, c in zip(body, rgb)]) + "\n"


def _psnr_at_bins(fn, entry_table):
    """Mean PSNR of the guard's CHECK renders (small spheres, brdfz's own environments): table vs fn."""
    from brdfz.runtime.guard import CHECK, GenericRenders, bin_angles

    from brdfz.brdf import Observations

    probe = GenericRenders(Observations([], [], [], np.zeros((0, 3))), CHECK)
    ref = fn(*bin_angles(probe.bins))
    truth = GenericRenders(Observations(*bin_angles(probe.bins), ref), CHECK)
    return truth.score(entry_table.stored.reshape(-1, 3)[probe.bins] * np.array([1 / 1500, 1.15 / 1500, 1.66 / 1500]))


@pytest.mark.slow  # a sparse encode of 50 rows and a table decode: about 10 s on 2 busy cores
def test_plan_measure_encode_round_trip(tmp_path):
    """plan -> a real measurement evaluated at those directions (a shipped RGL file's own
    interpolation) -> encode the file as it is -> the entry renders close to the material."""
    import brdfz
    from brdfz.archive.entries import CORRECTION_MEAN_COS
    from brdfz.formats.rgl import RglBsdf

    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    bsdf = RglBsdf.from_file(os.path.join(here, "brdfz", "demo", "aurora_white_rgb.bsdf"))
    plan = run_main("plan", "50").stdout
    path = tmp_path / "measured.csv"
    path.write_text(_measure(plan, bsdf.eval_rusinkiewicz))
    r = run_main("encode", path, "-o", tmp_path / "m.brdfz", "--metadata", "full")
    assert r.returncode == 0, r.stderr
    entry = brdfz.open(tmp_path / "m.brdfz")["measured"]
    assert entry.metadata["extra"]["observations"] == 50
    assert entry.metadata["encoder"]["sparse"] == "map" and "sample_log_rmse" in entry.metadata["errors"]
    assert entry.raw.correction[0] & CORRECTION_MEAN_COS  # an EPFL material: the model's EPFL form won
    assert _psnr_at_bins(bsdf.eval_rusinkiewicz, entry.merl_table()) > 45  # 50.0 dB when written


def test_encoding_a_sample_list_is_deterministic_and_latent_only(tmp_path):
    plan = run_main("plan", "20").stdout
    body = plan.strip().splitlines()
    text = body[0] + ",r,g,b\n" + "".join(f"{line},0.1,0.12,0.2\n" for line in body[1:])
    p = tmp_path / "grey.csv"
    p.write_text(text)
    a = run_main("encode", p, "-o", tmp_path / "a.brdfz")
    b = run_main("encode", p, "-o", tmp_path / "b.brdfz")
    assert a.returncode == 0 and b.returncode == 0, a.stderr
    assert (tmp_path / "a.brdfz").read_bytes() == (tmp_path / "b.brdfz").read_bytes()
    r = run_main("encode", p, "--mode", "mainnet", "-o", tmp_path / "c.brdfz")
    assert r.returncode == 1 and "latent entry" in r.stderr and not (tmp_path / "c.brdfz").exists()


def test_stdin_sample_list_through_a_real_process(tmp_path):
    plan = run_main("plan", "20").stdout
    body = plan.strip().splitlines()
    text = body[0] + ",r,g,b\n" + "".join(f"{line},0.3,0.3,0.3\n" for line in body[1:])
    r = brdfz("encode", "-", "-o", tmp_path / "s.brdfz", input=text, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    bad = brdfz("encode", "-", "-o", tmp_path / "t.brdfz", input=text.replace("0.3,0.3,0.3", "0.3,x,0.3", 1),
                text=True, timeout=120)
    assert bad.returncode == 1 and bad.stderr.count("\n") == 1 and "-: line 2, column g" in bad.stderr
    assert not (tmp_path / "t.brdfz").exists()


@pytest.mark.parametrize("n,mean_cos", [pytest.param(400, True, marks=pytest.mark.slow), (100, False)],
                         ids=["400-epfl-form", "100-merl-form"])
def test_the_sparse_search_finds_a_latent_at_least_as_good_as_the_one_measured(n, mean_cos):
    """Samples decoded from a known latent (a material of the prior, in either form the released
    model has): the fit must reach an energy no higher than that latent's own, the basin a
    search that screens too few starts loses once hundreds of samples make the energy rugged."""
    from brdfz.brdf import Observations
    from brdfz.formats.samples import angles_to_vectors
    from brdfz.geometry import dirs_to_rusinkiewicz
    from brdfz.plan import plan_rows
    from brdfz.runtime.model import NPRuntime
    from brdfz.runtime.sparse import fit_sparse_latent, latent_prior

    rt = NPRuntime()
    prior = latent_prior(rt)
    u_true = np.array([1.2, -0.8, 0.5, 1.5, -1.0, 0.3, -0.6])  # |u| ~ 2.5: inside the prior, far from its mean
    z = prior.z(u_true).astype(np.float32)
    wi, wo = angles_to_vectors(*np.radians(plan_rows(n, rt)[1]).T)
    th, td, pd = dirs_to_rusinkiewicz(wi, wo)
    f = rt.decode_fr(z, th, td, pd, mean_cos_input=mean_cos)
    fit = fit_sparse_latent(rt, Observations(th, td, pd, f, name="known", source_format="samples"))
    assert fit.mean_cos == mean_cos
    assert fit.energy <= 0.5 * float(u_true @ u_true) * 1.01  # the known latent's energy: its data term is 0
    assert fit.rmse < 0.02  # the decoded samples themselves, to within 2%


@pytest.mark.slow  # a full-data encode and a 400-sample fit: about 15 s
def test_the_sparse_search_reaches_the_full_data_latent_on_a_real_file():
    """400 planned directions of a real RGL measurement (one set aside for developing the sparse
    encoder): the fit's energy must not exceed that of the file's full-data latent on the same
    samples. A search that screened 64 samples and carried 6 starts on fell into the MERL form
    here (through a CSV, 2.9x the energy and 17 dB worse: 2026-12-24-sparse-fit-search.json)."""
    import brdfz
    from brdfz.brdf import Observations
    from brdfz.formats.rgl import RglBsdf
    from brdfz.formats.samples import angles_to_vectors
    from brdfz.geometry import dirs_to_rusinkiewicz, mean_cos
    from brdfz.plan import plan_rows
    from brdfz.runtime.model import NPRuntime
    from brdfz.runtime.sparse import SIGMA, fit_sparse_latent, latent_prior, value_transform
    from helpers import shared_path

    path = shared_path("data", "rgl", "chm_light_blue_rgb.bsdf")
    rt = NPRuntime()
    wi, wo = angles_to_vectors(*np.radians(plan_rows(400, rt)[1]).T)
    th, td, pd = dirs_to_rusinkiewicz(wi, wo)
    f = np.clip(RglBsdf.from_file(path).eval_rusinkiewicz(th, td, pd), 0, None)
    fit = fit_sparse_latent(rt, Observations(th, td, pd, f, name="chm", source_format="samples"))
    z_full = brdfz.encode(path).raw.z.astype(np.float32)
    decoded = rt.conventions.unmap_values(rt.decode_mapped(rt.features(th, td, pd), z_full))
    r = value_transform(decoded / mean_cos(th, td, pd)[:, None]) - value_transform(f)
    u = latent_prior(rt).u(z_full)
    assert fit.mean_cos
    assert fit.energy <= 0.5 * float(np.sum(r * r)) / SIGMA ** 2 + 0.5 * float(u @ u)
