"""The encoder's path-traced view (runtime.truth): silhouettes included, against the input as its
renderer evaluates it."""

import os

import numpy as np
import pytest

from brdfz.formats import load_observations
from brdfz.geometry import cos_terms
from brdfz.runtime.truth import RIM_COS, TruthRenders
from conftest import REPO

DEMO = os.path.join(REPO, "brdfz", "demo", "irid_flake_paint2_rgb.bsdf")


@pytest.fixture(scope="module")
def rgl_obs():
    return load_observations(DEMO)


def test_the_view_reaches_the_silhouette(rgl_obs):
    tr = TruthRenders(rgl_obs)
    ci, co = cos_terms(*tr.angles)
    view = np.concatenate([e[3][:, 2] for e in tr.envs])  # the camera's cosine of every term
    assert view.min() < 1.5 * min(RIM_COS) and np.all(view > 0) and np.all(ci > 0)


def test_an_rgl_reference_is_the_file_with_the_camera_as_its_incident_direction(rgl_obs):
    tr = TruthRenders(rgl_obs)
    cam = np.concatenate([e[3] for e in tr.envs])
    light = np.concatenate([e[2] for e in tr.envs])
    # f_r of the file with the camera as its incident direction reproduces the reference exactly
    f = rgl_obs.eval_cos(cam, light) / light[:, 2:3]
    assert tr.score(f) >= 199.0
    # the file's reciprocal MERL-grid interpolation does not: grazing views differ
    assert tr.score(np.asarray(rgl_obs.interpolant(*tr.angles))) < 80.0


def test_scores_rank_a_worse_material_lower(rgl_obs):
    tr = TruthRenders(rgl_obs)
    cam = np.concatenate([e[3] for e in tr.envs])
    light = np.concatenate([e[2] for e in tr.envs])
    f = rgl_obs.eval_cos(cam, light) / light[:, 2:3]
    assert tr.score(1.05 * f) > tr.score(1.2 * f) > tr.score(np.full_like(f, np.inf))


@pytest.mark.slow
def test_a_level_that_renders_no_closer_than_the_latent_gives_way_to_it():
    """On this RGL file the mainNet levels render further from the file than its latent entry in
    the path-traced view: asked for one, the encoder stores the latent entry and says why."""
    import brdfz

    e = brdfz.encode(DEMO, level="large", finetune_steps=100)
    assert e.kind == "latent" and e.encoding["level"] == "tiny"
    assert "renders no closer" in e.encoding["fallbacks"]["large"]
