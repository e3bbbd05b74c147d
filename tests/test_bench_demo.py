"""The data of ``brdfz bench``'s demo: three RGL measurements shipped in the package, with their
provenance beside them, materials the released model saw in training."""

import hashlib
import os
import re

import numpy as np
import pytest

from brdfz.bench.demo import DEMO_DIR, DEMO_MEASURED, demo_file, demo_materials, SEEN_SPLIT
from brdfz.errors import BrdfzError
from brdfz.formats.rgl import RglBsdf

from helpers import REPO, need_shared


def test_each_shipped_measurement_is_the_file_its_provenance_names():
    provenance = open(os.path.join(DEMO_DIR, "PROVENANCE.md"), encoding="utf-8").read()
    assert "CC0" in provenance and "Dupuy" in provenance
    listed = dict(re.findall(r"`(\w+)\.bsdf` \|[^|]*\| `([0-9a-f]{64})`", provenance))
    assert sorted(listed) == sorted(DEMO_MEASURED)
    for name, digest in listed.items():
        with open(demo_file(name), "rb") as f:
            assert hashlib.sha256(f.read()).hexdigest() == digest, name
    assert sorted(f[:-5] for f in os.listdir(DEMO_DIR) if f.endswith(".bsdf")) == sorted(DEMO_MEASURED)


def test_the_shipped_measurements_are_the_shared_rgl_files_unchanged():
    for name in DEMO_MEASURED:
        shared = need_shared("data", "rgl", name + ".bsdf")
        with open(shared, "rb") as a, open(demo_file(name), "rb") as b:
            assert a.read() == b.read(), name


def test_the_released_model_has_a_latent_for_each_demo_measurement():
    with np.load(need_shared("data", "npbrdf", "npbrdf_reference.npz")) as z:
        names = {str(n) for n in z["names"]}
    assert set(DEMO_MEASURED) <= names


def test_the_demo_measurements_read_as_isotropic_rgb_and_are_labelled_seen_in_training():
    for m in demo_materials():
        if m.source != "rgl":
            continue
        assert m.split == SEEN_SPLIT
        bsdf = RglBsdf.from_file(m.path)
        assert len(bsdf.observations()) > 1000


def test_the_demo_data_is_package_data_and_not_ignored():
    text = open(os.path.join(REPO, "pyproject.toml"), encoding="utf-8").read()
    assert '"demo/*.bsdf"' in text and '"demo/*.md"' in text
    ignore = open(os.path.join(REPO, ".gitignore"), encoding="utf-8").read().splitlines()
    assert ignore.index("!brdfz/demo/*.bsdf") > ignore.index("*.bsdf")


def test_an_unknown_demo_measurement_is_a_one_line_error():
    with pytest.raises(BrdfzError, match="no demo measurement 'gold'"):
        demo_file("gold")
