"""A model's conventions, read from its ``model.json``: what goes into the networks and how.

Two models that share an architecture can still disagree on everything around it: which angle
features the networks see, how BRDF values are compressed, what the encoder must be fed, and in
which form RGL/EPFL measurements were learned. Those are data of the model, not code of brdfz:

    "conventions": {
      "features": [{"angle": "cos(2 phi_d)", "scale": 0.5, "offset": 0.5}, ...],   # x_k = scale * angle + offset
      "value_mapping": {"log1p_times": 4, "scale": 0.15},    # y = log1p^n(f) / scale
      "encoder_input": "full-grid" | "observations",
      "rgl_input": "mean-cos" | "f_r"
    }

- ``encoder_input``: ``observations`` means the encoder averages over the valid observations it
  is given; ``full-grid`` means it was trained on every entry of the 90x90x180 MERL grid, with
  below-horizon and missing entries as y = 0, and expects that mean (the released model: feeding
  only the valid entries shifts the mean and costs 13-28 dB). A partial input (sparse
  observations, an RGL file's samples) is then turned into an estimate of that full-grid mean.
- ``rgl_input``: the released model learned EPFL materials as f_r (cos theta_i + cos theta_o)/2.
  ``mean-cos`` feeds RGL inputs in that form and divides the decoded values by the mean cosine;
  ``f_r`` feeds them as measured. Which is better is measured (see the model card).

A manifest without ``conventions`` is an older brdfz model (brdfz-np7): sqrt-warped features,
observation-mean encoder, RGL inputs as f_r.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ModelError

HALF_PI = np.pi / 2

# The angle terms a feature may be built from (all of Rusinkiewicz theta_h, theta_d, phi_d).
ANGLE_TERMS = {
    "theta_h": lambda th, td, pd: th,
    "sqrt(theta_h/(pi/2))": lambda th, td, pd: np.sqrt(np.clip(th, 0, None) / HALF_PI),
    "theta_d": lambda th, td, pd: td,
    "cos(2 phi_d)": lambda th, td, pd: np.cos(2 * pd),
    "sin(2 phi_d)": lambda th, td, pd: np.sin(2 * pd),
}
ENCODER_INPUTS = ("observations", "full-grid")
RGL_INPUTS = ("f_r", "mean-cos")

BRDFZ_NP7 = {
    "features": [{"angle": "sqrt(theta_h/(pi/2))", "scale": 1.0, "offset": 0.0},
                 {"angle": "theta_d", "scale": 1 / HALF_PI, "offset": 0.0},
                 {"angle": "sin(2 phi_d)", "scale": 1.0, "offset": 0.0},
                 {"angle": "cos(2 phi_d)", "scale": 1.0, "offset": 0.0}],
    "value_mapping": {"log1p_times": 4, "scale": 0.15},
    "encoder_input": "observations",
    "rgl_input": "f_r",
}

RELEASED_NPBRDF = {
    "features": [{"angle": "cos(2 phi_d)", "scale": 0.5, "offset": 0.5},
                 {"angle": "sin(2 phi_d)", "scale": 0.5, "offset": 0.5},
                 {"angle": "theta_h", "scale": 1 / HALF_PI, "offset": 0.0},
                 {"angle": "theta_d", "scale": 1 / HALF_PI, "offset": 0.0}],
    "value_mapping": {"log1p_times": 4, "scale": 0.15},
    "encoder_input": "full-grid",
    "rgl_input": "mean-cos",
}


@dataclass(frozen=True)
class Conventions:
    features: tuple  # ((term, scale, offset), ...)
    log1p_times: int
    y_scale: float
    encoder_input: str
    rgl_input: str

    @classmethod
    def from_manifest(cls, manifest: dict, where: str = "") -> "Conventions":
        c = manifest.get("conventions", BRDFZ_NP7)
        try:
            feats = tuple((f["angle"], float(f["scale"]), float(f["offset"])) for f in c["features"])
            vm = c["value_mapping"]
            conv = cls(feats, int(vm["log1p_times"]), float(vm["scale"]), str(c["encoder_input"]),
                       str(c["rgl_input"]))
        except (KeyError, TypeError, ValueError) as e:
            raise ModelError(f"model.json: malformed conventions ({type(e).__name__}: {e})", where or None) from None
        unknown = [t for t, _, _ in conv.features if t not in ANGLE_TERMS]
        if unknown:
            raise ModelError(f"model.json: unknown feature angle term(s) {unknown} "
                             f"(known: {', '.join(ANGLE_TERMS)})", where or None)
        if conv.encoder_input not in ENCODER_INPUTS:
            raise ModelError(f"model.json: unknown encoder_input {conv.encoder_input!r}", where or None)
        if conv.rgl_input not in RGL_INPUTS:
            raise ModelError(f"model.json: unknown rgl_input {conv.rgl_input!r}", where or None)
        if not 1 <= conv.log1p_times <= 8 or not conv.y_scale > 0:
            raise ModelError("model.json: value_mapping out of range", where or None)
        return conv

    @property
    def n_features(self) -> int:
        return len(self.features)

    def angle_features(self, theta_h, theta_d, phi_d) -> np.ndarray:
        th, td, pd = (np.asarray(v, np.float64) for v in (theta_h, theta_d, phi_d))
        return np.stack([s * ANGLE_TERMS[t](th, td, pd) + o for t, s, o in self.features],
                        axis=-1).astype(np.float32)

    def map_values(self, f) -> np.ndarray:
        v = np.clip(np.asarray(f, dtype=np.float64), 0, None)
        for _ in range(self.log1p_times):
            v = np.log1p(v)
        return (v / self.y_scale).astype(np.float32)

    def unmap_values(self, y) -> np.ndarray:
        v = self.y_scale * np.clip(np.asarray(y, dtype=np.float64), 0, None)
        for _ in range(self.log1p_times):
            v = np.expm1(v)
        return v
