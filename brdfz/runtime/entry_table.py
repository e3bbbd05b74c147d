"""An archive entry's dense MERL table, and the model a latent entry needs (embedded in its archive,
or shipped), loaded once per process."""

from __future__ import annotations

from ..archive import LatentEntry, MainnetEntry
from ..archive.correction import entry_decoding
from ..brdf import MerlTable
from ..errors import BrdfzError, ModelError
from .embedded import EmbeddedDecoder
from .mainnet.decode import decode_mainnet_table
from .model import NPRuntime, cached_runtime, shipped_models


def decode_entry(entry, archive=None, runtime: NPRuntime | None = None, progress=None) -> MerlTable:
    """A latent or mainnet entry -> the dense MERL table (missing = below the horizon)."""
    if isinstance(entry, MainnetEntry):
        return decode_mainnet_table(entry.layers, name=entry.name)
    if isinstance(entry, LatentEntry):
        runtime = runtime or runtime_for(entry, archive)
        if not entry.matches_model(runtime.sha256):  # format 2.0 stores a 16-byte model ID
            raise ModelError(
                f"entry {entry.name!r} needs model {entry.model_name} ({bytes(entry.model_hash).hex()[:16]}), "
                f"but {runtime.name} ({runtime.sha256.hex()[:16]}) is loaded")
        correction, mean_cos_input = entry_decoding(entry)
        return runtime.decode_table(entry.z, name=entry.name, progress=progress, mean_cos_input=mean_cos_input,
                                    correction=correction, residual=entry.residual_layers)
    raise BrdfzError(f"entry {getattr(entry, 'name', '?')!r} is not a decodable BRDF entry")


def runtime_for(entry, archive=None) -> NPRuntime:
    """The runtime whose decoder hash matches a latent entry: embedded in the archive, or shipped
    (loaded once per process, kept under the model ID)."""
    key = bytes(entry.model_id)  # the first 16 bytes of the model's SHA-256
    return cached_runtime(key, lambda: _find_runtime(entry, archive, key))


def _find_runtime(entry, archive, key: bytes) -> NPRuntime:
    if archive is not None:
        for m in archive.models():
            if bytes(m.sha256)[:16] == key:
                return EmbeddedDecoder(m)
    for folder, sha in shipped_models().items():
        if bytes.fromhex(sha)[:16] == key:
            rt = NPRuntime(folder)
            if bytes(rt.sha256)[:16] == key:  # the manifest's hash is the file's
                return rt
    raise ModelError(
        f"entry {entry.name!r} was encoded with model {entry.model_name or '(unnamed)'} ({key.hex()[:16]}); "
        f"no shipped model ({', '.join(shipped_models())}) has that decoder and the archive embeds none")
