"""brdfz: compression of measured BRDFs in the neural-process latent space of Zheng et al. (2021).

The package is laid out as the pipeline: ``formats`` (MERL and RGL readers/writers) ->
``corpus`` (reference and analytic tables) -> ``model`` (torch training, optional) ->
``runtime`` (ONNX Runtime encode/decode, no torch) -> ``archive`` (the .brdfz file format) ->
``bench`` (rendering metrics and baselines).

The API for pipelines sits at the top (``brdfz.api``, docs/python.md)::

    import brdfz
    lib = brdfz.open("library.brdfz")
    rgb = lib["gold-paint"].table()           # (90, 90, 180, 3) f_r
    lib.add(brdfz.encode("steel.bsdf"))
    lib.save()
"""

__version__ = "0.1.0"

from .brdf import MerlTable, Observations  # noqa: E402,F401
from .errors import BrdfzError, FormatError, ModelError, OutputExistsError, UnsupportedError  # noqa: E402,F401
from .archive.errors import ArchiveError, EntryNotFoundError, InvalidEntryError  # noqa: E402,F401
from .archive.lock import LockTimeoutError  # noqa: E402,F401
from .api import Archive, Entry, encode, open  # noqa: E402,F401,A004

__all__ = [
    "Archive", "Entry", "encode", "open", "MerlTable", "Observations", "BrdfzError", "FormatError", "ModelError",
    "OutputExistsError", "UnsupportedError", "ArchiveError", "EntryNotFoundError", "InvalidEntryError",
    "LockTimeoutError", "__version__",
]
