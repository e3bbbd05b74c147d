"""One benchmark input as the latent benchmarks see it (latent_oracle, latent_plus_variants,
latent_ceiling, latent_objectives): its reference renders under the bench scenes, its observations,
its convention and the released encoder's latent for it."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from brdfz.bench.render import ReferenceScorer
from brdfz.bench.runner import Material
from brdfz.brdf import MerlTable, merl_geometric_mask
from brdfz.formats import load_observations


@dataclass
class LatentInput:
    name: str
    set: str  # "rgl" or "nbrdf": the README's two real sets
    scorer: ReferenceScorer
    obs: object
    mean_cos: bool  # the model reads this input as f_r (cos theta_i + cos theta_o) / 2
    mu: np.ndarray  # the released encoder's latent

    def score_valid(self, f: np.ndarray) -> list:
        """Bench PSNRs of f_r given at the valid bins, in the grid's C order."""
        rgb = np.full((90, 90, 180, 3), np.nan)
        rgb[merl_geometric_mask()] = f
        return self.scorer.psnrs(MerlTable.from_rgb(rgb, name=self.name))


def latent_input(rt, path: str, scenes: list) -> LatentInput:
    name = os.path.splitext(os.path.basename(path))[0]
    rgl = path.endswith(".bsdf")
    scorer = ReferenceScorer(Material(name, "rgl" if rgl else "merl", path).load(), scenes)
    obs = load_observations(path)
    mu, _ = rt.encode(obs)
    return LatentInput(name, "rgl" if rgl else "nbrdf", scorer, obs, rt.uses_mean_cos(obs), mu)
