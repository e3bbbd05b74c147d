"""A decoder embedded in an archive (``ModelEntry``): decodes latents without the shipped model."""

from __future__ import annotations

import hashlib
from functools import cached_property

import numpy as np

from .model import merl_grid_features, run_decoder, table_from_mapped
from .session import make_session


class EmbeddedDecoder:
    def __init__(self, model_entry, threads: int | None = None):
        self.name = model_entry.name
        self.onnx_bytes = model_entry.onnx_bytes
        self.threads = threads

    @cached_property
    def sha256(self) -> bytes:
        return hashlib.sha256(self.onnx_bytes).digest()

    @cached_property
    def _decoder(self):
        return make_session(self.onnx_bytes, self.threads)

    def decode_mapped(self, x: np.ndarray, z: np.ndarray, progress=None) -> np.ndarray:
        return run_decoder(self._decoder, x, z, progress)

    def decode_table(self, z, name: str = "", progress=None):
        return table_from_mapped(self.decode_mapped(merl_grid_features(), z, progress), name)
