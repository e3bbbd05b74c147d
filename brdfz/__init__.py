"""brdfz: compression of measured BRDFs in the neural-process latent space of Zheng et al. (2021).

The package is laid out as the pipeline: ``formats`` (MERL and RGL readers/writers) ->
``corpus`` (reference and analytic tables) -> ``model`` (torch training, optional) ->
``runtime`` (ONNX Runtime encode/decode, no torch) -> ``archive`` (the .brdfz file format) ->
``bench`` (rendering metrics and baselines).
"""

__version__ = "0.1.0"

from .brdf import MerlTable, Observations  # noqa: E402,F401
from .errors import BrdfzError, FormatError, UnsupportedError  # noqa: E402,F401
