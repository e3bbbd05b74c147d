"""Deterministic analytic BRDFs rendered to MERL tables: the embedded demo corpus and test fixtures.

Each material is Lambert diffuse plus a microfacet specular lobe (GGX or Beckmann normal
distribution, separable Smith shadowing, Schlick or conductor Fresnel), all in closed form on
Rusinkiewicz angles: with phi_h = 0, cos(h.wi) = cos(theta_d).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..brdf import MerlTable
from ..geometry import cos_terms


@dataclass(frozen=True)
class Microfacet:
    diffuse: tuple  # albedo per channel (f_r = albedo / pi)
    specular: tuple  # scale of the specular lobe per channel
    alpha: float  # roughness (GGX alpha or Beckmann m)
    distribution: str = "ggx"  # "ggx" | "beckmann" | "none"
    fresnel: str = "schlick"  # "schlick" | "conductor"
    f0: tuple = (0.04, 0.04, 0.04)  # Schlick normal-incidence reflectance
    eta: tuple = (1.0, 1.0, 1.0)  # conductor complex IOR, real part
    k: tuple = (0.0, 0.0, 0.0)  # conductor complex IOR, imaginary part

    def fresnel_term(self, cos_d: np.ndarray) -> np.ndarray:
        c = np.clip(cos_d, 0.0, 1.0)[:, None]
        if self.fresnel == "schlick":
            f0 = np.asarray(self.f0)
            return f0 + (1.0 - f0) * (1.0 - c) ** 5
        eta, k = np.asarray(self.eta), np.asarray(self.k)
        c2 = c * c
        s2 = 1.0 - c2
        t0 = eta * eta - k * k - s2
        a2b2 = np.sqrt(t0 * t0 + 4 * eta * eta * k * k)
        a = np.sqrt(np.maximum(0.5 * (a2b2 + t0), 0.0))
        rs = (a2b2 + c2 - 2 * a * c) / (a2b2 + c2 + 2 * a * c)
        t1 = c2 * a2b2 + s2 * s2
        rp = rs * (t1 - 2 * a * c * s2) / (t1 + 2 * a * c * s2)
        return 0.5 * (rs + rp)

    def _d_and_g1(self, cos_h, cos_t):
        a2 = self.alpha ** 2
        ch2 = np.clip(cos_h, 1e-12, 1.0) ** 2
        tan2_h = (1.0 - ch2) / ch2

        def tan2(c):
            c2 = np.clip(c, 1e-12, 1.0) ** 2
            return (1.0 - c2) / c2

        if self.distribution == "ggx":
            d = a2 / (np.pi * ch2 * ch2 * (a2 + tan2_h) ** 2)
            g1 = lambda c: 2.0 / (1.0 + np.sqrt(1.0 + a2 * tan2(c)))  # noqa: E731
        else:
            d = np.exp(-tan2_h / a2) / (np.pi * a2 * ch2 * ch2)

            def g1(c):
                t = np.sqrt(tan2(c))
                b = 1.0 / np.maximum(self.alpha * t, 1e-12)
                return np.where(b < 1.6, (3.535 * b + 2.181 * b * b) / (1 + 2.276 * b + 2.577 * b * b), 1.0)

        return d, g1

    def __call__(self, theta_h, theta_d, phi_d) -> np.ndarray:
        ci, co = cos_terms(theta_h, theta_d, phi_d)
        f = np.repeat((np.asarray(self.diffuse) / np.pi)[None, :], np.size(ci), axis=0)
        if self.distribution != "none":
            d, g1 = self._d_and_g1(np.cos(theta_h), None)
            g = g1(ci) * g1(co)
            spec = d * g / (4.0 * np.clip(ci, 1e-6, None) * np.clip(co, 1e-6, None))
            f = f + np.asarray(self.specular) * spec[:, None] * self.fresnel_term(np.cos(theta_d))
        f[(ci <= 0) | (co <= 0)] = 0.0
        return f


ANALYTIC_MATERIALS = {
    "lambert-white": Microfacet((0.80, 0.80, 0.80), (0, 0, 0), 1.0, distribution="none"),
    "lambert-terracotta": Microfacet((0.55, 0.25, 0.15), (0, 0, 0), 1.0, distribution="none"),
    "ggx-red-plastic": Microfacet((0.50, 0.06, 0.05), (1, 1, 1), 0.12, "ggx", "schlick"),
    "ggx-blue-gloss": Microfacet((0.04, 0.10, 0.45), (1, 1, 1), 0.05, "ggx", "schlick"),
    "beckmann-gray-rough": Microfacet((0.30, 0.30, 0.30), (1, 1, 1), 0.45, "beckmann", "schlick"),
    "ggx-gold": Microfacet((0, 0, 0), (1, 1, 1), 0.18, "ggx", "conductor",
                           eta=(0.143, 0.374, 1.442), k=(3.983, 2.385, 1.603)),
    "beckmann-copper": Microfacet((0, 0, 0), (1, 1, 1), 0.30, "beckmann", "conductor",
                                  eta=(0.200, 0.924, 1.102), k=(3.912, 2.452, 2.142)),
    "ggx-aluminium-brushed": Microfacet((0.02, 0.02, 0.02), (1, 1, 1), 0.25, "ggx", "conductor",
                                        eta=(1.657, 0.880, 0.521), k=(9.224, 6.270, 4.837)),
}


def analytic_table(name: str) -> MerlTable:
    table = MerlTable.from_function(ANALYTIC_MATERIALS[name], name=name)
    table.meta["source"] = "analytic"
    return table


def materialize_analytic(out_dir: str, names=None, force: bool = False):
    import time

    from ..formats.merl import write_merl

    done = []
    for name in names or ANALYTIC_MATERIALS:
        path = os.path.join(out_dir, f"{name}.binary")
        if os.path.exists(path) and not force:
            done.append((name, path, None))
            continue
        t0 = time.perf_counter()
        write_merl(analytic_table(name), path, force=True)
        done.append((name, path, time.perf_counter() - t0))
    return done
