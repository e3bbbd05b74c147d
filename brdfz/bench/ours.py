"""brdfz's own modes in the bench: ``brdfz-latent`` and ``brdfz-mainnet``.

Both run the real encode path (``brdfz.codec``): observations -> ONNX encoder -> refined latent
(-> hyperNet -> fine-tuned mainNet). An RGL input is encoded from its native observations and
their interpolation, not from the dense table the bench uses as the reference (the mainNet's
candidate fits: ``brdfz.runtime.mainnet.input_fit``), as for any .bsdf input of ``brdfz encode``.
Storage is bytes per BRDF in a library of the benched materials (``brdfz.archive.sizes.entry_cost``:
the entry's record and metadata plus its share of the file header and model table, format 2.0);
``shared_bytes`` is the decoder graph a latent needs (counted once, Eq. 13).
A mainnet entry needs no shared data.
"""

from __future__ import annotations

import os

from ..brdf import MerlTable
from ..errors import BrdfzError
from .methods import Encoded, Method, MethodUnavailable, register_method


def _observations(table: MerlTable):
    path = table.meta.get("path")
    if table.meta.get("source") == "rgl" and path:
        from ..formats.rgl import RglBsdf

        return RglBsdf.from_file(path).observations()
    return table.to_observations()


class _Ours(Method):
    mode = "latent"

    def __init__(self, ctx):
        from ..runtime.model import NPRuntime

        try:
            from ..runtime.model import default_model

            self.runtime = NPRuntime(ctx.options.get("model") or (None if self.mode == "latent" else default_model(self.mode)))
        except BrdfzError as e:
            raise MethodUnavailable(str(e)) from None
        if self.mode == "mainnet" and not self.runtime.has("hypernet"):
            raise MethodUnavailable(f"model {self.runtime.name} has no hyperNet")
        self.shared_bytes = len(self.runtime.decoder_bytes) if self.mode == "latent" else 0
        self.library_size = max(1, len(ctx.materials))  # the benched materials as one library

    def encode_settings(self):
        from ..codec import EncodeSettings

        return EncodeSettings(mode=self.mode)  # brdfz encode's defaults

    def encode(self, table: MerlTable) -> Encoded:
        from ..archive.sizes import entry_cost
        from ..archive.storage import stored_form
        from ..levels import encode_at_level

        res = encode_at_level(_observations(table), self.runtime, self.encode_settings(),
                                  name=table.name or "brdf")
        entry = stored_form(res.entry)  # as brdfz encode stores it (float16 latent, compact metadata)
        return Encoded(payload=entry, nbytes=round(entry_cost(entry, self.library_size)),
                       meta={"seconds": res.seconds, "energy": self.energy(entry)})

    def energy(self, entry) -> dict:
        """The energy check of the stored entry (``brdfz.runtime.plausible``, limit 1): its largest
        directional albedo down to grazing, where, and whether it is at most 1 (+ tolerance)."""
        from ..archive import MainnetEntry
        from ..runtime import plausible

        if isinstance(entry, MainnetEntry):
            v = plausible.mainnet_check(entry.layers, None)
        else:
            v = plausible.latent_check(self.runtime, entry, None)
        return dict(v.to_dict(), energy_ok=v.energy_ok)

    def decode(self, encoded: Encoded) -> MerlTable:
        from ..runtime.entry_table import decode_entry

        return decode_entry(encoded.payload, runtime=self.runtime)

    def notes(self):
        return [f"{self.name}: model {self.runtime.name} ({os.path.basename(self.runtime.folder)})"]


class Latent(_Ours):
    name = "brdfz-latent"
    description = "brdfz: encoder + refinement -> 7-D latent -> shared decoder"
    mode = "latent"


class Mainnet(_Ours):
    name = "brdfz-mainnet"
    description = "brdfz: hyperNet -> fine-tuned standalone mainNet (mixed8 int8/float16, brdfz encode's default)"
    mode = "mainnet"


register_method("brdfz-latent", Latent, description=Latent.description)
register_method("brdfz-mainnet", Mainnet, description=Mainnet.description)


class Level(_Ours):
    """One level of ``brdfz encode --level`` (``brdfz.levels``): the size knob's points in the bench."""

    description = ("brdfz encode --level NAME (tiny = the latent entry; small = the latent with a residual "
                   "network; the others standalone mainNets)")

    def __init__(self, ctx, name):
        from ..levels import get_level

        self.level = get_level(name.rsplit("-", 1)[1])
        self.mode = "mainnet" if self.level.kind == "mainnet" else "latent"  # the model its entries need
        self.name = name
        super().__init__(ctx)

    def encode_settings(self):
        from ..codec import EncodeSettings

        return EncodeSettings(level=self.level.name)


def _level_factory(ctx, name):
    return Level(ctx, name)


register_method("brdfz-level", _level_factory, description=Level.description, default=False,
                pattern=r"brdfz-level-(tiny|small|default|large|max)",
                expand=lambda ctx: [f"brdfz-level-{n}" for n in ("tiny", "small", "default", "large", "max")])
