"""NBRDF's released fits as a bench peer on the RGL files they cover (and no row elsewhere)."""

import json
import os

from click.testing import CliRunner

from brdfz.cli.main import cli
from conftest import REPO, need_shared


def test_nbrdf_peer_rows_on_rgl_files_only(tmp_path):
    need_shared("data", "nbrdf", "rgl_nbrdf_shared.npz")
    rgl = os.path.join(REPO, "brdfz", "demo", "aurora_white_rgb.bsdf")
    out = tmp_path / "b.json"
    r = CliRunner().invoke(cli, ["bench", rgl, "--methods", "nbrdf", "--resolution", "16", "--lights", "16",
                                 "--json", str(out), "-q"])
    assert r.exit_code == 0, r.output
    rows = json.loads(out.read_text())["results"]
    row = next(x for x in rows if x["method"] == "nbrdf")
    assert row["bytes"] == 2700 and row["psnr"]["default"] > 30  # the authors' fit of this very file
    assert row["peak_ratio"]["default"] < 2


def test_nbrdf_peer_has_no_row_on_other_inputs(tmp_path):
    need_shared("data", "nbrdf", "rgl_nbrdf_shared.npz")
    out = tmp_path / "b.json"
    r = CliRunner().invoke(cli, ["bench", "--analytic", "lambert-white", "--methods", "nbrdf,npf", "--resolution",
                                 "16", "--lights", "16", "--json", str(out), "-q"])
    assert r.exit_code == 0, r.output
    methods = {x["method"] for x in json.loads(out.read_text())["results"]}
    assert "nbrdf" not in methods and "npf" in methods
