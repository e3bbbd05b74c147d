"""Training data: MERL tables and RGL files as (features, mapped values) point sets in memory.

Each material keeps only its own observations (valid MERL entries, or an RGL file's native
adaptive samples: no resampling). A step draws, for a batch of materials, target points with
replacement; the randomness of step ``s`` comes only from (seed, s), so a resumed or distributed
run draws exactly what an uninterrupted single-process run draws.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..errors import BrdfzError
from ..formats import load_observations
from ..mainnet import mainnet_features, map_values

SUPPORTED_EXTENSIONS = (".binary", ".bsdf")


def list_inputs(paths, exclude=()) -> list[str]:
    """Files given directly, plus .binary/.bsdf files in given folders (other files ignored)."""
    files = []
    for p in paths:
        if os.path.isdir(p):
            for f in sorted(os.listdir(p)):
                if f.lower().endswith(SUPPORTED_EXTENSIONS):
                    files.append(os.path.join(p, f))
        elif os.path.isfile(p):
            files.append(p)
        else:
            raise BrdfzError("no such file or folder", p)
    excluded = set(exclude)
    return [f for f in files if os.path.splitext(os.path.basename(f))[0] not in excluded]


@dataclass
class Material:
    name: str
    x: np.ndarray  # (N, 4) float32 features
    y: np.ndarray  # (N, 3) float32 mapped values
    source: str


def load_material(path: str, conventions=None) -> Material:
    """A file's training points in a model's conventions (brdfz's own when None).

    For a ``full-grid`` model (the released one) the points are what its encoder was trained on:
    every MERL grid entry, with the value the input gives above the horizon (an RGL file's own
    interpolation at the bin centres, in the model's RGL convention) and y = 0 below it.
    """
    obs = load_observations(path)
    if conventions is None or conventions.encoder_input != "full-grid":
        ok = np.all(np.isfinite(obs.rgb), axis=1)
        obs = obs.subset(ok)
        if conventions is None:
            return Material(obs.name, mainnet_features(obs.theta_h, obs.theta_d, obs.phi_d), map_values(obs.rgb),
                            obs.source_format)
        return Material(obs.name, conventions.angle_features(obs.theta_h, obs.theta_d, obs.phi_d),
                        conventions.map_values(obs.rgb), obs.source_format)
    from ..brdf import merl_geometric_mask, merl_grid_angles, merl_index
    from ..geometry import mean_cos

    th, td, pd = (g.ravel() for g in merl_grid_angles())
    above = merl_geometric_mask().ravel()
    f = np.zeros((th.size, 3))
    if obs.interpolant is not None:
        f[above] = np.asarray(obs.interpolant(th[above], td[above], pd[above]), np.float64)
    else:
        i, j, k = merl_index(obs.theta_h, obs.theta_d, obs.phi_d)
        f[(i * 90 + j) * 180 + k] = obs.rgb
    f = np.where(np.isfinite(f), np.clip(f, 0, None), 0.0)
    f[~above] = 0.0
    if conventions.rgl_input == "mean-cos" and obs.source_format == "rgl":
        f *= mean_cos(th, td, pd)[:, None]
    return Material(obs.name, conventions.angle_features(th, td, pd), conventions.map_values(f), obs.source_format)


class PointSampler:
    def __init__(self, materials: list[Material], seed: int):
        if not materials:
            raise BrdfzError("no training materials")
        self.materials = materials
        self.seed = seed

    def batch(self, step: int, n_materials: int, n_targets: int):
        """(material indices (B,), x (B, N, 4), y (B, N, 3), n_context, noise-seed) for one step."""
        rng = np.random.default_rng([self.seed, step])
        m = len(self.materials)
        which = rng.choice(m, size=n_materials, replace=n_materials > m)
        x = np.empty((n_materials, n_targets, 4), np.float32)
        y = np.empty((n_materials, n_targets, 3), np.float32)
        for b, k in enumerate(which):
            mat = self.materials[k]
            idx = rng.integers(0, mat.x.shape[0], size=n_targets)
            x[b] = mat.x[idx]
            y[b] = mat.y[idx]
        n_context = int(rng.integers(1, n_targets + 1))
        return which, x, y, n_context
