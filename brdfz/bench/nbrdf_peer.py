"""NBRDF (Sztrajman et al. 2021) as a bench peer, ``nbrdf``: the published per-material network at
mainNet size, as its authors fitted it.

One 6-21-21-3 MLP per material (675 weights, 2,700 bytes as float32) from the authors' own
release (``../shared/data/nbrdf/``: their fits of the 19 RGL files, ``rgl_nbrdf_shared.npz``).
It is not refitted here: the method looks the input up by name and renders the released fit, so
it has a row for the RGL files they fitted and none for anything else. (On the NBRDF MERL tables the
released fits are the reference itself.)
"""

from __future__ import annotations

from ..brdf import MerlTable
from ..errors import BrdfzError
from .methods import Encoded, Method, MethodUnavailable, register_method

RGL_FITS = ("../shared/data/nbrdf/rgl_nbrdf_shared.npz",)
NBRDF_RGL_ENV = "BRDFZ_NBRDF_RGL"
WEIGHTS = 6 * 21 + 21 + 21 * 21 + 21 + 21 * 3 + 3  # 675


class NbrdfPeer(Method):
    name = "nbrdf"
    description = "NBRDF (Sztrajman et al. 2021): the authors' 6-21-21-3 fit of the file (675 float32), RGL inputs"

    def __init__(self, ctx):
        from ..corpus.nbrdf import NbrdfFits
        from ..corpus.reference import find_data_file

        path = find_data_file(None, NBRDF_RGL_ENV, RGL_FITS)
        if path is None:
            raise MethodUnavailable("NBRDF's RGL fits rgl_nbrdf_shared.npz not found (set $BRDFZ_NBRDF_RGL)")
        try:
            self.fits = NbrdfFits(path)
        except BrdfzError as e:
            raise MethodUnavailable(str(e)) from None

    def applies(self, table: MerlTable) -> bool:
        return table.meta.get("source") == "rgl" and table.name in self.fits.names

    def encode(self, table: MerlTable) -> Encoded:
        if not self.applies(table):
            raise BrdfzError(f"NBRDF has no released fit of {table.name!r} (it covers the 19 RGL files)")
        return Encoded(payload=table.name, nbytes=WEIGHTS * 4)

    def decode(self, encoded: Encoded) -> MerlTable:
        return self.fits.table(encoded.payload)


register_method("nbrdf", NbrdfPeer, description=NbrdfPeer.description)
