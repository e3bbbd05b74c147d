"""Latent entries -> standalone mainnet entries (``brdfz convert LIB --to mainnet``).

A latent entry needs the shared ONNX decoder; a mainnet entry needs nothing but its own 2.5 KB of
weights, so every tool that reads mainnets (the C library, the shader exporter) can render any
library once its latents are converted. Per latent entry:

1. its dense MERL table is decoded exactly as ``brdfz decode`` does (correction and mean-cos form
   included): that table, not the original material, is the target, so the conversion needs
   nothing but the library;
2. the start is the hyperNet's mainNet for z when the entry's model ships one (else, or when it
   fits worse, a generic random mainNet);
3. fine-tuning on the table's bins under the ``highlight`` objective (``finetune.OBJECTIVES``):
   80% of the points drawn by the linear render error a mapped error causes, so sharp peaks
   (f_r ~ 500 at theta_h = 0) keep their height; the int8 dtypes then continue the float16 fit
   through their rounding and choose a checkpoint by renders of the latent's table under the
   generated environments and by the objective's error on held-out bins (``quantized``).

Deterministic: fixed seeds, single-threaded torch products, and nothing measured in time is
stored, so the same library gives the same bytes.
"""

from __future__ import annotations

import numpy as np

from ...mainnet import DEFAULT_WIDTHS
from .table_fit import (  # noqa: F401 (the names convert's callers have always imported from here)
    CONVERT_EVAL_POINTS, CONVERT_POINTS, ConvertSettings, _start_layers, fit_table, table_targets,
)


def converted_metadata(entry, settings: ConvertSettings, info: dict) -> dict:
    """The latent entry's metadata, with what made the mainnet: the conversion's settings under
    ``encoder``, its errors (against the latent's table) under ``errors``, and the latent it was
    converted from under ``extra.converted_from``."""
    meta = {k: v for k, v in dict(entry.metadata).items() if k not in ("encoder", "errors")}
    old_encoder = entry.metadata.get("encoder")
    extra = dict(meta.get("extra") or {}) if isinstance(meta.get("extra"), dict) else {}
    source = {"kind": "latent", "model_id": bytes(entry.model_id).hex()}
    if getattr(entry, "model_name", ""):
        source["model_name"] = entry.model_name
    source["z"] = [float(f"{v:.6g}") for v in np.asarray(entry.z, np.float32)]
    if getattr(entry, "correction", None) is not None:
        source["correction_kind"] = int(entry.correction[0])
    if isinstance(old_encoder, dict) and old_encoder:
        source["encoder"] = old_encoder
    extra["converted_from"] = source
    meta["encoder"] = {"name": "brdfz convert", "mode": "mainnet", "mainnet_dtype": settings.dtype,
                       "finetune_steps": settings.steps, "objective": settings.objective, "seed": settings.seed}
    meta["errors"] = {k: v for k, v in info.items() if k.endswith("mapped_rmse")}
    meta["extra"] = extra
    return meta


def convert_entry(entry, archive=None, settings: ConvertSettings | None = None, runtime=None, table=None):
    """A latent entry -> (MainnetEntry with the same name, info). ``runtime``: the entry's model
    (default: the one ``brdfz decode`` would use); ``table``: its decoded table, if already made."""
    from ...archive import MainnetEntry
    from ..entry_table import decode_entry, runtime_for

    settings = settings or ConvertSettings()
    settings.check()
    runtime = runtime or runtime_for(entry, archive)
    table = decode_entry(entry, archive, runtime) if table is None else table
    start = _start_layers(runtime, entry.z, DEFAULT_WIDTHS)
    layers, info = fit_table(table, settings, start=start)
    layers, info = plausible_conversion(entry, table, layers, info, start, settings.dtype)
    return MainnetEntry(entry.name, layers, settings.dtype, converted_metadata(entry, settings, info)), info


def plausible_conversion(entry, table, layers, info, start, dtype: str):
    """The fitted network, or the hyperNet's start when the fit fails the physical checks
    (``runtime.plausible``: no energy invented at grazing angles, no fireflies); neither passing
    is an error naming the entry, so that no implausible mainNet is ever stored."""
    from ..plausible import ImplausibleError, mainnet_check, table_albedo
    from .quantized import stored_or_none

    reference = table_albedo(table)
    verdict = mainnet_check(layers, reference)
    if verdict.ok:
        return layers, info
    start_q = stored_or_none(start, dtype) if start is not None else None
    if start_q is not None and mainnet_check(start_q, reference).ok:
        return start_q, {k: v for k, v in info.items() if k != "mainnet_mapped_rmse"} | {"fallback_to_start": 1}
    raise ImplausibleError(f"entry {entry.name!r}: its mainNet fails the physical checks ({verdict.reason()})")
