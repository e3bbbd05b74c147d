"""The paper's released neural-process model (Zheng et al. 2021) as a peer method, ``paper-np``.

Encode: the released encoder on the full input table (``ReferenceModel.encode_full_table``), giving
the 7-D latent mean (28 bytes as float32). Decode: the released decoder evaluated at every MERL bin
centre above the horizon. Materials of EPFL/RGL origin (``.bsdf`` inputs and ``*_rgb`` names) follow
the released model's EPFL convention: its training data carried the mean cosine factor
(cos theta_i + cos theta_o) / 2, so f_r is multiplied by it before encoding and the decoded values
are divided by it. Shared storage: the decoder weights (float32), counted once, as in the paper's
Eq. 13; the encoder is not counted (it is only needed to make archives, not to read them).
"""

from __future__ import annotations

import numpy as np

from ..brdf import MERL_SHAPE, MerlTable, merl_geometric_mask, merl_grid_angles
from ..geometry import cos_terms
from .methods import Encoded, Method, MethodUnavailable, register_method

LATENT_DIM = 7
_CHUNK = 1 << 15
_GEO: dict = {}


def _geometry():
    if not _GEO:
        mask = merl_geometric_mask()
        th, td, pd = merl_grid_angles()
        ci, co = cos_terms(th, td, pd)
        _GEO.update(flat=np.flatnonzero(mask.ravel()), th=th[mask], td=td[mask], pd=pd[mask],
                    mean_cos=np.clip(0.5 * (ci + co), 1e-3, None)[mask])
    return _GEO


def uses_epfl_convention(table: MerlTable) -> bool:
    from ..corpus.reference import is_epfl

    if "epfl" in table.meta:
        return bool(table.meta["epfl"])
    return table.meta.get("source") == "rgl" or is_epfl(table.name)


class PaperNpMethod(Method):
    name = "paper-np"
    description = "the paper's released NP model: its encoder -> 7-D latent -> its decoder"

    def __init__(self, ctx):
        import os

        if ctx.reference_path and not os.path.isfile(ctx.reference_path):
            raise MethodUnavailable(f"reference weights {ctx.reference_path} not found")
        self.model = ctx.reference_model()  # raises MethodUnavailable without the weights
        self.shared_bytes = int(sum(v.nbytes for k, v in self.model.arrays.items() if k.startswith("dec.")))

    def prepare(self, table: MerlTable) -> None:
        _geometry()

    def encode(self, table: MerlTable) -> Encoded:
        epfl = uses_epfl_convention(table)
        src = table
        if epfl:
            geo = _geometry()
            rgb = table.rgb.reshape(-1, 3)
            scaled = np.full_like(rgb, np.nan)
            scaled[geo["flat"]] = rgb[geo["flat"]] * geo["mean_cos"][:, None]
            src = MerlTable.from_rgb(scaled.reshape(MERL_SHAPE + (3,)), name=table.name)
        z = np.asarray(self.model.encode_full_table(src), dtype="<f4").reshape(LATENT_DIM)
        return Encoded(payload=z, nbytes=int(z.nbytes), meta={"epfl": epfl, "name": table.name})

    def decode_points(self, z, theta_h, theta_d, phi_d, epfl: bool) -> np.ndarray:
        """f_r (N, 3) decoded from latent ``z`` at the given angles (all above the horizon)."""
        from ..corpus.reference import paper_features, paper_unmap

        z = np.asarray(z, dtype=np.float32)
        n = np.size(theta_h)
        vals = np.empty((n, 3))
        for s in range(0, n, _CHUNK):
            sl = slice(s, s + _CHUNK)
            x = paper_features(theta_h[sl], theta_d[sl], phi_d[sl])
            vals[sl] = paper_unmap(self.model.decode_mapped(x, z))
        if epfl:
            ci, co = cos_terms(theta_h, theta_d, phi_d)
            vals /= np.clip(0.5 * (ci + co), 1e-3, None)[:, None]
        return vals

    def decode(self, encoded: Encoded) -> MerlTable:

        geo = _geometry()
        vals = self.decode_points(encoded.payload, geo["th"], geo["td"], geo["pd"], bool(encoded.meta.get("epfl")))
        rgb = np.full((int(np.prod(MERL_SHAPE)), 3), np.nan)
        rgb[geo["flat"]] = vals
        return MerlTable.from_rgb(rgb.reshape(MERL_SHAPE + (3,)), name=encoded.meta.get("name", ""))


register_method("paper-np", PaperNpMethod, description=PaperNpMethod.description)
