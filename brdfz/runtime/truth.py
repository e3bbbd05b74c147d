"""What the encoder chooses candidates by: the CHECK environments seen as a path tracer sees them.

The CHECK renders (``runtime.guard``) look MERL bins up at the pixel centres of small orthographic
spheres: they never reach the silhouette, where the camera direction is grazing, and they compare
against the input's reciprocal MERL-grid form. A user's path tracer reaches every silhouette, and
an RGL file rendered by Mitsuba's ``measured`` plugin is not reciprocal: its value for a camera
direction ``wi`` and a light direction ``wo`` is the file's own ``f cos theta_o`` with ``wi`` as
its incident direction. Candidates that fit the grid better can render worse there (measured: the
small level's residual and the mainNet levels on RGL files lost up to 3 dB of path-traced PSNR on
the outer rim of the sphere while gaining inside; docs/rendering.md).

:class:`TruthRenders` renders, under CHECK's environments (never a bench environment):

* the pixels of a ``RESOLUTION`` x ``RESOLUTION`` orthographic sphere, plus a ring of
  ``RIM_AZIMUTHS`` normals at each view cosine of ``RIM_COS`` (the silhouette, down to grazing);
* ``LIGHTS`` median-cut lights per environment;
* ``f`` evaluated at the exact direction pairs (no bin lookup), for candidates and reference;
* the reference: the input as its renderer evaluates it (an RGL file: its own evaluation with the
  camera direction as the incident one, as ``measured`` does; otherwise the input's interpolation,
  or its table looked up trilinearly).

Scores are mean PSNR over the environments, peak = the reference image's maximum.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..geometry import dirs_to_rusinkiewicz

RESOLUTION = 24
RIM_COS = (0.3, 0.2, 0.12, 0.06, 0.03, 0.01)
RIM_AZIMUTHS = 32
LIGHTS = 64


def _normals() -> np.ndarray:
    """World normals of the sphere pixels and of the rim ring (camera on -X, looking along +X)."""
    from ..bench.render import CAMERA_FORWARD, CAMERA_RIGHT, CAMERA_UP, Sphere

    inner = Sphere.create(RESOLUTION).normals
    az = (np.arange(RIM_AZIMUTHS) + 0.5) / RIM_AZIMUTHS * 2 * np.pi
    rings = []
    for c in RIM_COS:
        s = np.sqrt(1 - c * c)
        rings.append(s * np.cos(az)[:, None] * CAMERA_RIGHT + s * np.sin(az)[:, None] * CAMERA_UP
                     - c * CAMERA_FORWARD)
    return np.concatenate([inner] + rings)


@lru_cache(maxsize=4)
def _geometry(names: tuple):
    """Per environment: (pixel of each term, light irradiance (T, 3), local wi = light, local wo =
    camera), and the Rusinkiewicz angles of all terms of all environments."""
    from ..bench.render import CAMERA_FORWARD, _local_frames
    from .guard import generic_environment

    n = _normals()
    t, b = _local_frames(n)
    cam = -CAMERA_FORWARD
    wo_all = np.stack([t @ cam, b @ cam, n @ cam], axis=-1)
    envs = []
    for name in names:
        lights = generic_environment(name).lights(LIGHTS)
        pix, wi, wo, irr = [], [], [], []
        for wl, e in zip(lights.directions, lights.irradiance):
            ci = n @ wl
            lit = np.nonzero(ci > 0)[0]
            wi.append(np.stack([t[lit] @ wl, b[lit] @ wl, ci[lit]], axis=-1))
            wo.append(wo_all[lit])
            pix.append(lit)
            irr.append(np.broadcast_to(e, (lit.size, 3)))
        envs.append(tuple(np.concatenate(a) for a in (pix, irr, wi, wo)))
    wi = np.concatenate([e[2] for e in envs])
    wo = np.concatenate([e[3] for e in envs])
    return envs, dirs_to_rusinkiewicz(wi, wo), n.shape[0]


class TruthRenders:
    """The renders above for one input; :meth:`score` takes ``f`` at :attr:`angles`."""

    def __init__(self, obs, names=None):
        from .guard import CHECK

        self.names = tuple(names or CHECK.names)
        self.envs, self.angles, self.n_pixels = _geometry(self.names)
        self.sizes = [e[0].size for e in self.envs]
        self.ref_images = self._reference(obs)
        self.peaks = [max(float(im.max()), 1e-12) for im in self.ref_images]

    def _images(self, terms: np.ndarray) -> list:
        """(T, 3) radiance of every term (f cos theta_light E) -> one image per environment."""
        out, start = [], 0
        for (pix, _, _, _), size in zip(self.envs, self.sizes):
            img = np.zeros((self.n_pixels, 3))
            np.add.at(img, pix, terms[start:start + size])
            out.append(img)
            start += size
        return out

    def _cos_light_irradiance(self) -> np.ndarray:
        return np.concatenate([wi[:, 2:3] * irr for _, irr, wi, _ in self.envs])

    def _reference(self, obs) -> list:
        eval_cos = getattr(obs, "eval_cos", None)
        if eval_cos is not None:
            # the renderer's own evaluation: the camera direction is the file's incident direction
            wi = np.concatenate([e[3] for e in self.envs])
            wo = np.concatenate([e[2] for e in self.envs])
            irr = np.concatenate([e[1] for e in self.envs])
            return self._images(np.nan_to_num(np.asarray(eval_cos(wi, wo), np.float64), nan=0.0) * irr)
        if obs.interpolant is not None:
            f = np.asarray(obs.interpolant(*self.angles), np.float64)
        else:
            from ..render.material import TableBrdf
            from .mainnet.sampling import observations_table

            f = TableBrdf(observations_table(obs), "merl", "linear").eval_angles(*self.angles)
        return self._images(np.nan_to_num(np.clip(f, 0, None), nan=0.0) * self._cos_light_irradiance())

    def score(self, f: np.ndarray) -> float:
        """Mean PSNR (dB) over the environments of f_r (T, 3) at :attr:`angles`."""
        with np.errstate(all="ignore"):
            terms = np.where(np.isfinite(f), np.clip(f, 0, None), 1e30) * self._cos_light_irradiance()
            ps = []
            for im, ref, peak in zip(self._images(terms), self.ref_images, self.peaks):
                mse = float(np.mean((im - ref) ** 2))
                ps.append(10 * np.log10(peak * peak / mse) if mse > 0 else 200.0)
        v = float(np.mean(ps))
        return v if np.isfinite(v) else float("-inf")

    def score_layers(self, layers) -> float:
        """The score of a mainNet (its stored float32 layers)."""
        from ..mainnet import mainnet_brdf

        if layers is None:
            return float("-inf")
        with np.errstate(all="ignore"):
            return self.score(mainnet_brdf(layers, *self.angles))

    def score_entry(self, entry, runtime=None) -> float:
        """The score of an archive entry: a mainNet's network, or a latent entry through its
        decoder (``runtime``: its model) with its correction and residual."""
        from ..archive import MainnetEntry

        if isinstance(entry, MainnetEntry):
            return self.score_layers(entry.layers)
        from ..archive.correction import entry_decoding
        from ..mainnet import mainnet_features, residual_eval
        from .refine import PointDecoder

        correction, mean_cos = entry_decoding(entry)
        dec = PointDecoder(runtime, *self.angles, mean_cos)
        y = dec.mapped(entry.z)
        if entry.residual is not None:
            y = y + residual_eval(entry.residual_layers, mainnet_features(*self.angles))
        return self.score(dec.fr(y, correction))
