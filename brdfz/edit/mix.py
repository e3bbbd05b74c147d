"""New latent entries from old ones: interpolation (``mix_entries``) and trait edits (``edit_entry``).

Both act on latent entries only, and only within one model: a latent means nothing outside the
decoder it was made for, so entries of different models (different decoder SHA-256) are refused.

Mainnet entries are refused too, on purpose. A mainnet entry stores the weights of its own small
network after 1,000 steps of fine-tuning on its measurement; the latent its hyperNet started from
is not stored, and the fine-tuned weights have left the hyperNet's output manifold. Interpolating
the weights of two independently tuned networks is not a blend of the two materials (their hidden
units are not aligned); re-running the hyperNet on an interpolated latent would need latents the
entries do not hold. Mix or edit the latent entries of the same inputs and encode the result with
``--mode mainnet`` if a standalone network is wanted.
"""

from __future__ import annotations

import numpy as np

from ..errors import BrdfzError
from .appearance import entries_path
from .blend import blend
from .geodesic import check_path_t, geodesic_path, path_point
from .space import model_key, model_label, space_for_entry

MIX_SOURCE = "brdfz"
PATHS = ("line", "geodesic", "appearance")


def require_latent(entry, what: str):
    from ..archive import LatentEntry, MainnetEntry

    if isinstance(entry, MainnetEntry):
        raise BrdfzError(
            f"entry {entry.name!r} is a mainnet entry: {what} needs latent entries (a mainnet entry "
            f"stores fine-tuned network weights, not a latent; blending the weights of two networks "
            f"does not blend the materials). Encode the inputs in latent mode")
    if not isinstance(entry, LatentEntry):
        raise BrdfzError(f"entry {entry.name!r} ({entry.kind}) is not a latent entry")


def mix_weights(n: int, t: float | None = None, weights=None) -> np.ndarray:
    """Weights of an n-way blend: ``t`` for two inputs ((1 - t, t)), or explicit weights (normalized)."""
    if weights is not None:
        if t is not None:
            raise BrdfzError("give either -t or --weights, not both")
        w = np.asarray(list(weights), np.float64)
        if w.size != n:
            raise BrdfzError(f"{w.size} weights for {n} inputs")
        if not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
            raise BrdfzError("weights must be finite, non-negative and not all zero")
        return w / w.sum()
    if n == 1:
        raise BrdfzError("mix needs at least two inputs")
    if n == 2:
        t = 0.5 if t is None else float(t)
        if not np.isfinite(t):
            raise BrdfzError(f"-t must be a finite number, got {t}")
        return np.array([1.0 - t, t])
    if t is not None:
        raise BrdfzError(f"-t blends two inputs; give --weights for {n}")
    return np.full(n, 1.0 / n)


def _entry_kwargs(like, correction=None, mean_cos: bool = False, block=None) -> dict:
    """Constructor options of LatentEntry beyond format 1.0: the storage dtype of ``like``, and the
    correction block (``block`` as stored, or built from gain/offset values and the mean-cos form)."""
    kw = {}
    if getattr(like, "dtype", None) not in (None, "float32"):
        kw["dtype"] = like.dtype
    if block is None and (correction is not None or mean_cos):
        from ..archive.correction import correction_block

        block = correction_block(correction, mean_cos)
    if block is not None:
        kw["correction"] = block
    return kw


def mix_entries(entries, weights, name: str = "mix", path: str = "line", archive=None, progress=None):
    """A LatentEntry whose latent is the weighted sum of the inputs' (one model, weights summing to 1).

    Weights outside [0, 1] (t < 0 or t > 1) extrapolate along the line between the materials.
    ``path="geodesic"`` (two inputs, t = weights[1] in [0, 1]): the latent at t along the discrete
    geodesic of the decoder's mapped output (``brdfz.edit.geodesic``) instead of the line;
    ``path="appearance"``: along the geodesic of linear, cosine-weighted reflectance and the
    directional albedo (``brdfz.edit.appearance``); ``archive`` may hold the decoder. ``progress(n)``
    counts a curved path's solver iterations (``brdfz.edit.geodesic.ITERATIONS`` in all).
    """
    from ..archive import LatentEntry

    entries = list(entries)
    for e in entries:
        require_latent(e, "mix")
    first = entries[0]
    for e in entries[1:]:
        if model_key(e) != model_key(first):
            raise BrdfzError(
                f"entries {first.name!r} ({model_label(first)}) and {e.name!r} ({model_label(e)}) belong to different "
                f"models; only latents of the same model can be mixed")
        if e.dim != first.dim:
            raise BrdfzError(f"entries {first.name!r} and {e.name!r} have latents of {first.dim} and {e.dim} values")
    w = np.asarray(weights, np.float64)
    z, corr, mean_cos = blend(entries, w)
    if path not in PATHS:
        raise BrdfzError(f"unknown blend path {path!r} ({', '.join(PATHS)})")
    path_info = None
    if path != "line":
        article = "an" if path[0] in "aeiou" else "a"
        if len(entries) != 2:
            raise BrdfzError(f"{article} {path} blend takes two inputs, got {len(entries)}")
        check_path_t(w[1])  # before the path is solved: tens of seconds
        space = space_for_entry(first, archive)
        if path == "geodesic":
            Z, path_info = geodesic_path(space, first.z, entries[1].z, progress=progress)
        else:
            Z, path_info = entries_path(entries, space, progress=progress)
        z = path_point(Z, float(w[1]))
    formats = {e.metadata.get("source_format", "") for e in entries}
    fmt = formats.pop() if len(formats) == 1 else ""  # a common source format is kept
    meta = {"source_format": fmt or MIX_SOURCE,
            "description": "blend of " + ", ".join(f"{x:.4g} x {e.name}" for x, e in zip(w, entries)),
            "extra": {"mix": {"inputs": [e.name for e in entries], "weights": [float(f"{x:.6g}") for x in w]}}}
    if path_info is not None:
        meta["extra"]["mix"]["path"] = path
        meta["description"] += {"geodesic": " along the decoder's geodesic",
                                "appearance": " along the appearance geodesic"}[path]
    dtypes = {getattr(e, "dtype", "float32") for e in entries}
    like = first if len(dtypes) == 1 else None
    return LatentEntry(name, z, first.model_hash, first.model_name, meta, **_entry_kwargs(like, corr, mean_cos))


def parse_trait(spec: str) -> tuple[str, float]:
    """``glossy=+0.5`` -> ("glossy", 0.5)."""
    name, sep, amount = spec.partition("=")
    if not sep or not name.strip():
        raise BrdfzError(f"trait edit {spec!r} is not NAME=AMOUNT (e.g. glossy=+0.5)")
    try:
        value = float(amount)
    except ValueError:
        raise BrdfzError(f"trait edit {spec!r}: amount {amount!r} is not a number") from None
    if not np.isfinite(value):
        raise BrdfzError(f"trait edit {spec!r}: amount must be finite")
    return name.strip(), value


def edit_latent(z, space, edits) -> np.ndarray:
    """z + sum(amount * unit trait direction) for (trait, amount) in ``edits``."""
    out = np.asarray(z, np.float64).copy()
    for trait, amount in edits:
        d = space.trait(trait)
        if d.size != out.size:
            raise BrdfzError(f"trait {trait!r} of model {space.name} has {d.size} values, the latent {out.size}")
        out += amount * d
    return out.astype(np.float32)


def edit_entry(entry, space, edits, name: str | None = None):
    """A LatentEntry moved along the model's trait directions (``edits``: [(trait, amount), ...])."""
    from ..archive import LatentEntry

    require_latent(entry, "a trait edit")
    edits = list(edits)
    if not edits:
        raise BrdfzError("no trait edit given (--trait NAME=AMOUNT)")
    z = edit_latent(entry.z, space, edits)
    meta = json_copy(entry.metadata)
    meta.pop("errors", None)  # error estimates against the source no longer describe the edit
    extra = dict(meta.get("extra", {}))
    history = list(extra.get("trait_edits", []))  # cumulative over successive edits
    history += [[k, float(f"{v:.6g}")] for k, v in edits]
    extra["trait_edits"] = history
    meta["extra"] = extra
    # the entry's correction block (gain/offset, mean-cos form) and residual network correct the
    # decoder's output, and apply to the moved latent as well
    return LatentEntry(name or entry.name, z, entry.model_hash, entry.model_name, meta,
                       residual=getattr(entry, "residual", None),
                       **_entry_kwargs(entry, block=getattr(entry, "correction", None)))


def json_copy(d: dict) -> dict:
    import json

    return json.loads(json.dumps(d))
