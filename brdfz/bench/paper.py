"""The paper's method as published, ``paper-np``: the released encoder's latent, decoded at every bin.

Zheng et al. (2021) encode a BRDF with the encoder alone (no per-material optimisation) and decode
it with the decoder at every entry. This runs the converted released model shipped with brdfz
(``brdfz/models/npbrdf``) through ONNX Runtime exactly that way: the full grid fed to the encoder,
RGL/EPFL inputs in its mean-cosine convention, the decoder evaluated at all 1,096,216 bins in fp32
(no phi_d interpolation). Storage: 7 float32 (28 bytes); shared: the decoder weights (float32),
counted once as in the paper's Eq. 13. Not in ``all``: its full decode is slow, and ``brdfz-latent``
reports the same encoder output among its candidates (benchmarks/latent_released.py).
"""

from __future__ import annotations

import numpy as np

from ..brdf import MerlTable
from ..errors import BrdfzError
from .methods import Encoded, Method, MethodUnavailable, register_method
from .ours import _observations

RELEASED_MODEL = "npbrdf"


class PaperNpMethod(Method):
    name = "paper-np"
    description = "the paper's method: released encoder -> 7-D latent -> released decoder at every bin (fp32)"

    def __init__(self, ctx):
        from ..runtime.model import NPRuntime

        try:
            self.runtime = NPRuntime(RELEASED_MODEL)
        except BrdfzError as e:
            raise MethodUnavailable(str(e)) from None
        self.shared_bytes = int(sum(w * h for w, h in self._layer_shapes()) * 4)

    def _layer_shapes(self):
        c = self.runtime.manifest["config"]
        widths = [4 + c["latent_dim"], *c["dec_widths"], 3]
        return [(a + 1, b) for a, b in zip(widths, widths[1:])]

    def encode(self, table: MerlTable) -> Encoded:
        obs = _observations(table)
        mu, _ = self.runtime.encode(obs)
        z = np.asarray(mu, "<f4")
        return Encoded(payload=z, nbytes=int(z.nbytes),
                       meta={"mean_cos": self.runtime.uses_mean_cos(obs), "name": table.name})

    def decode(self, encoded: Encoded) -> MerlTable:
        return self.runtime.decode_table(encoded.payload, name=encoded.meta.get("name", ""),
                                         mean_cos_input=bool(encoded.meta.get("mean_cos")), phi_stride=1)


register_method("paper-np", PaperNpMethod, description=PaperNpMethod.description, default=False)
