"""Levels: a ladder of representations from ~80 bytes to ~16 KB per BRDF, and the choice among them.

``brdfz encode --level NAME | --max-bytes N | --target-psnr DB`` (docs/size-knob.md). Each level
is one representation:

  - ``tiny``: the latent entry (``brdfz encode``'s default: 7-D latent, refined, with the latent+
    correction when it renders better), ~80 bytes plus the shared decoder;
  - the others: standalone mainNets of a fixed topology and storage dtype, fitted to the input's own
    BRDF at the MERL bin centres (a MERL table's measured bins, an RGL file's own interpolation) by
    ``brdfz.runtime.mainnet.convert.fit_table``: the ``highlight`` objective (most points drawn by
    the linear render error a mapped error causes, so sharp peaks keep their height), the int8
    dtypes continuing the float16 fit through their rounding. The default topology starts from the
    hyperNet's mainNet for the input's latent; other topologies have no hyperNet and start from a
    seeded random network.

The ladder keeps only levels on the Pareto front of bytes against rendering PSNR measured on both
real sets (``benchmarks/size_curve.py``, numbers in docs/size-knob.md).

Every level's entry carries its CHECK score (``errors.check_psnr``: mean PSNR of small spheres
under the two generated CHECK environments of ``brdfz.runtime.guard``, never a bench environment),
the encoder's own estimate of how well it renders; ``--target-psnr`` chooses by it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import BrdfzError


@dataclass(frozen=True)
class Level:
    name: str
    kind: str  # "latent" | "mainnet"
    widths: tuple = ()
    dtype: str = ""
    steps: int = 0  # fine-tuning steps of the float16 fit (mainnet levels)
    summary: str = ""

    @property
    def params(self) -> int:
        from .runtime.mainnet.network import param_count

        return param_count(self.widths) if self.kind == "mainnet" else 0


LEVELS = (
    Level("tiny", "latent", summary="7-D latent (+ latent+ correction), shared decoder"),
    Level("small", "mainnet", (4, 16, 16, 12, 8, 3), "mixed8", 1500, "4-16-16-12-8-3 mainNet, mixed8"),
    Level("default", "mainnet", (4, 16, 32, 32, 16, 3), "mixed8", 1500, "4-16-32-32-16-3 mainNet, mixed8"),
    Level("large", "mainnet", (4, 32, 64, 64, 32, 3), "mixed8", 1500, "4-32-64-64-32-3 mainNet, mixed8"),
    Level("max", "mainnet", (4, 32, 64, 64, 32, 3), "float16", 1500, "4-32-64-64-32-3 mainNet, float16"),
)
LEVEL_NAMES = tuple(lv.name for lv in LEVELS)
DEFAULT_LEVEL = "tiny"  # brdfz encode's default stays the latent entry
FIT_POINTS = 65536  # bins fitted on, as brdfz convert


def get_level(name: str) -> Level:
    for lv in LEVELS:
        if lv.name == name:
            return lv
    raise BrdfzError(f"unknown level {name!r} (one of {', '.join(LEVEL_NAMES)})")


def level_of_entry(entry) -> str | None:
    """The ladder level an entry's representation is (its kind, topology and dtype), or None."""
    from .archive import LatentEntry, MainnetEntry

    if isinstance(entry, LatentEntry):
        return "tiny"
    if isinstance(entry, MainnetEntry):
        for lv in LEVELS:
            if lv.kind == "mainnet" and tuple(entry.widths) == lv.widths and entry.dtype == lv.dtype:
                return lv.name
    return None


# --- the input as a MERL table ----------------------------------------------------------------

def observations_table(obs):
    """A dense MERL table of the input: its own interpolation at the bin centres when it has one
    (an RGL file: what renderers use, defined at grazing angles its samples leave empty), else its
    observations put into their bins (a MERL table's measured entries)."""
    from .brdf import MerlTable, merl_index

    if obs.interpolant is not None:
        # Clipped at the largest measured value per channel: an RGL file's interpolation reaches
        # 1e5-4e5 1/sr at grazing theta_d (cardboard_rgb: 425,810, where its samples peak at 1,280),
        # and fitted to such spikes a mainNet overshoots far from them (-37 dB on that file).
        top = np.max(obs.rgb, axis=0) if len(obs) else np.full(3, np.inf)

        def fn(th, td, pd):
            return np.minimum(np.asarray(obs.interpolant(th, td, pd), np.float64), top)

        return MerlTable.from_function(fn, name=obs.name, chunk=1 << 17)
    rgb = np.full((90, 90, 180, 3), np.nan)
    i, j, k = merl_index(obs.theta_h, obs.theta_d, obs.phi_d)
    rgb[i, j, k] = obs.rgb
    return MerlTable.from_rgb(rgb, name=obs.name)


def check_psnr_of_layers(obs, layers, check=None) -> float:
    """Mean PSNR (dB) of a mainNet's renders under the CHECK environments against the input's."""
    from .features import angle_features, unmap_values
    from .runtime.guard import CHECK, GenericRenders
    from .runtime.mainnet.network import mainnet_eval_numpy

    check = check or GenericRenders(obs, CHECK)
    x = angle_features(*check.angles).astype(np.float32)
    with np.errstate(all="ignore"):
        v = check.score(unmap_values(mainnet_eval_numpy(layers, x).astype(np.float64)))
    return float(v) if np.isfinite(v) else float("-inf")


def encode_mainnet_level(obs, level: Level, seed: int = 0, runtime=None, table=None, steps: int | None = None,
                         name: str | None = None):
    """A MainnetEntry of ``level`` fitted to the input, and its info (errors, CHECK score).

    ``runtime``: a model with a hyperNet (the shipped npbrdf) for the default topology's start; ``table``:
    the input's table (:func:`observations_table`) when already made."""
    from .archive import MainnetEntry
    from .runtime.mainnet.convert import ConvertSettings, _start_layers, fit_table
    from .runtime.mainnet.network import DEFAULT_WIDTHS

    if level.kind != "mainnet":
        raise BrdfzError(f"level {level.name!r} is not a mainNet level")
    table = observations_table(obs) if table is None else table
    start = None
    if runtime is not None:
        mu, _ = runtime.encode(obs, seed=seed)
        start = _start_layers(runtime, mu, DEFAULT_WIDTHS)
        if start is not None and tuple(level.widths) != DEFAULT_WIDTHS:
            from .runtime.model import merl_grid_features

            xs = merl_grid_features()[:: 97]
            start = resize_layers(start, level.widths, xs, seed)
    settings = ConvertSettings(dtype=level.dtype, steps=level.steps if steps is None else int(steps),
                               seed=seed, objective="highlight", points=FIT_POINTS)
    from .runtime.guard import CHECK, GenericRenders
    from .runtime.mainnet.quantized import stored_or_none

    check = GenericRenders(obs, CHECK)
    layers, info = fit_table(table, settings, start=start, widths=level.widths)
    info = dict(info, check_psnr=round(check_psnr_of_layers(obs, layers, check), 2))
    start_q = stored_or_none(start, level.dtype) if start is not None else None
    floor = check_psnr_of_layers(obs, start_q, check) if start_q is not None else float("-inf")
    if settings.steps > 0 and info["check_psnr"] < floor:
        # The highlight objective can leave a net whose mapped output overshoots slightly where the
        # input is dim, which the ~log^4 mapping turns into 1e3-1e10x too bright (two RGL files,
        # docs/size-knob.md): then the plain mapped objective's fit, or the start itself, whichever
        # renders best under CHECK.
        import dataclasses

        plain, pinfo = fit_table(table, dataclasses.replace(settings, objective="mapped"), start=start,
                                 widths=level.widths)
        pinfo = dict(pinfo, check_psnr=round(check_psnr_of_layers(obs, plain, check), 2))
        best = max([(info["check_psnr"], 0), (pinfo["check_psnr"], 1), (floor, 2)])[1]
        if best == 1:
            layers, info, settings = plain, pinfo, dataclasses.replace(settings, objective="mapped")
        elif best == 2:
            layers, info = start_q, dict(info, check_psnr=round(floor, 2))
            settings = dataclasses.replace(settings, steps=0)
    meta = {"encoder": {"mode": "mainnet", "level": level.name, "mainnet_dtype": level.dtype,
                        "finetune_steps": settings.steps, "objective": settings.objective, "seed": seed},
            "errors": {k: float(f"{v:.4g}") for k, v in info.items()
                       if k.endswith("mapped_rmse") or k == "check_psnr"}}
    return MainnetEntry(name or obs.name or "brdf", layers, level.dtype, meta), info


def resize_layers(layers, widths, x, seed: int = 0):
    """A network of the same depth and the given hidden ``widths`` that starts from ``layers`` (the
    hyperNet's default mainNet), or None when the depth or the input/output sizes differ.

    A wider hidden layer keeps the old units, which get nothing from the new ones (zero rows), and
    adds units with random He-normal inputs that feed nothing yet (zero outgoing rows): with every
    layer at least as wide, the start computes exactly what ``layers`` computes and fine-tuning can
    only add to it. A narrower hidden layer keeps the units that carry the most (mean activation on
    the features ``x`` times the norm of their outgoing weights) and moves the dropped units' mean
    contribution into the next layer's biases. Either way the start already has the hyperNet's
    highlight: from a random start a small budget of steps does not find sharp peaks
    (docs/size-knob.md)."""
    old = (int(layers[0][0].shape[0]),) + tuple(int(W.shape[1]) for W, _ in layers)
    widths = tuple(int(w) for w in widths)
    if len(widths) != len(old) or widths[0] != old[0] or widths[-1] != old[-1]:
        return None
    rng = np.random.default_rng([seed, 4343])
    Ws = [np.array(W, np.float32) for W, _ in layers]
    bs = [np.array(b, np.float32) for _, b in layers]
    h = np.asarray(x, np.float32)
    for i in range(len(Ws) - 1):  # hidden layer i: the output of Ws[i], the input of Ws[i + 1]
        h = np.maximum(h @ Ws[i] + bs[i], 0)
        o, n = Ws[i].shape[1], widths[i + 1]
        if n < o:
            carry = h.mean(axis=0) * np.linalg.norm(Ws[i + 1], axis=1)
            keep = np.sort(np.argsort(-carry, kind="stable")[:n])
            drop = np.setdiff1d(np.arange(o), keep)
            bs[i + 1] = bs[i + 1] + h[:, drop].mean(axis=0) @ Ws[i + 1][drop]
            Ws[i], bs[i], Ws[i + 1] = Ws[i][:, keep], bs[i][keep], Ws[i + 1][keep]
            h = h[:, keep]
        elif n > o:
            a = Ws[i].shape[0]
            new_in = rng.normal(0.0, np.sqrt(2.0 / a), (a, n - o)).astype(np.float32)
            Ws[i] = np.concatenate([Ws[i], new_in], axis=1)
            bs[i] = np.concatenate([bs[i], np.full(n - o, 0.01, np.float32)])
            Ws[i + 1] = np.concatenate([Ws[i + 1], np.zeros((n - o, Ws[i + 1].shape[1]), np.float32)])
            # the new units feed nothing (zero rows above), so their activations do not matter here
            h = np.concatenate([h, np.zeros((h.shape[0], n - o), np.float32)], axis=1)
    return [(W, b) for W, b in zip(Ws, bs)]


# --- choosing a level ---------------------------------------------------------------------------

def entry_bytes(entry, metadata_mode: str = "compact", latent_dtype: str | None = None) -> int:
    """Bytes of the entry as a one-entry archive file (what ``brdfz encode`` writes for it)."""
    from .archive import Archive
    from .archive.storage import stored_form

    args = (metadata_mode,) if latent_dtype is None else (metadata_mode, latent_dtype)
    return len(Archive([stored_form(entry, *args)]).to_bytes())


def predicted_bytes(level: Level, name: str = "brdf") -> int:
    """Estimate of a one-entry file's bytes for ``level`` (a mainNet payload is fixed by topology
    and dtype up to how well it compresses; the latent entry's estimate is its largest form)."""
    from .archive import Archive, MainnetEntry
    from .archive.storage import stored_form
    from .runtime.mainnet.network import init_layers

    if level.kind == "latent":
        return 112 + len(name.encode())  # 7 float16 + correction block + compact check scores
    # Random normal weights and biases: they compress about as little as fitted ones (the archive
    # compresses payloads); the encoder checks the real entry's bytes against a budget anyway.
    rng = np.random.default_rng(0)
    layers = [(rng.standard_normal(W.shape).astype(np.float32), rng.standard_normal(b.shape).astype(np.float32))
              for W, b in init_layers(level.widths, 0)]
    e = MainnetEntry(name, layers, level.dtype, {"errors": {"mainnet_mapped_rmse": 0.01, "check_psnr": 50.0}})
    return len(Archive([stored_form(e)]).to_bytes())


def levels_within(max_bytes: int, name: str = "brdf") -> list[Level]:
    """The levels whose one-entry file fits ``max_bytes``, smallest first."""
    return [lv for lv in LEVELS if predicted_bytes(lv, name) <= max_bytes]


_MAINNET_RUNTIME: dict = {}


def _mainnet_runtime():
    """The shipped mainnet-mode model (its hyperNet starts the default topology's fit)."""
    from .runtime.model import NPRuntime, default_model

    if "rt" not in _MAINNET_RUNTIME:
        _MAINNET_RUNTIME["rt"] = NPRuntime(default_model("mainnet"))
    return _MAINNET_RUNTIME["rt"]


def encode_level(obs, level: Level, runtime, settings, source_file: str = "", name: str | None = None):
    """(entry, CHECK PSNR, seconds) of one level. ``runtime``: the latent model (level tiny)."""
    import dataclasses
    import time

    from .codec import LEVEL_FIELDS, encode_observations

    t = time.perf_counter()
    if level.kind == "latent":
        plain = dataclasses.replace(settings, mode="latent", **{k: None for k in LEVEL_FIELDS})
        res = encode_observations(obs, runtime, plain, source_file, name)
        entry = res.entry
        entry.metadata.setdefault("encoder", {})["level"] = level.name
        return entry, float(entry.metadata["errors"]["check_psnr"]), time.perf_counter() - t
    entry, info = encode_mainnet_level(obs, level, seed=settings.seed, runtime=_mainnet_runtime(),
                                       steps=settings.level_steps, name=name)
    meta = entry.metadata
    meta["source_file"] = source_file.rsplit("/", 1)[-1] if source_file else ""
    meta["source_format"] = obs.source_format or "observations"
    return entry, float(info["check_psnr"]), time.perf_counter() - t


def encode_at_level(obs, runtime, settings, source_file: str = "", name: str | None = None):
    """Encode as ``brdfz encode`` does: the size knob's choice when the settings ask for one
    (``level``, ``max_bytes``, ``target_psnr``), else :func:`brdfz.codec.encode_observations`."""
    from .codec import encode_observations, prepare_observations

    if not settings.uses_levels:
        return encode_observations(obs, runtime, settings, source_file, name)
    return encode_by_level(prepare_observations(obs, settings, source_file), runtime, settings, source_file, name)


def encode_by_level(obs, runtime, settings, source_file: str = "", name: str | None = None):
    """``brdfz encode --level / --max-bytes / --target-psnr``: an EncodeResult of the chosen level.

    --level: that level. --max-bytes N: the largest level whose one-entry file (default compact
    metadata) fits N bytes (if the encoded entry comes out larger, the next smaller level), or the
    latent entry when that renders better under CHECK. With
    --target-psnr DB (alone, or within --max-bytes' levels): levels are encoded from the smallest
    up and the first whose CHECK score reaches DB is stored; when none does, the one with the best
    CHECK score (its score says by how much the target was missed)."""
    from .codec import EncodeResult

    entry_name = name or obs.name or "brdf"
    if settings.level is not None:
        pool = [get_level(settings.level)]
    else:
        pool = list(LEVELS)
    if settings.max_bytes is not None:
        fits = {lv.name for lv in levels_within(int(settings.max_bytes), entry_name)}
        pool = [lv for lv in pool if lv.name in fits]
        if not pool:
            smallest = min(predicted_bytes(lv, entry_name) for lv in LEVELS)
            raise BrdfzError(f"no level fits {settings.max_bytes} bytes (the smallest, {LEVELS[0].name}, "
                             f"takes up to {smallest})", source_file or None)
    if settings.target_psnr is None:
        order = pool[::-1]  # the best first; smaller ones only if it comes out over the budget
    else:
        order = pool  # the smallest first
    seconds, scores, done = {}, {}, []
    chosen = None
    for lv in order:
        entry, score, dt = encode_level(obs, lv, runtime, settings, source_file, name)
        seconds[lv.name] = dt
        scores[lv.name] = round(score, 2)
        if settings.max_bytes is not None and entry_bytes(entry) > settings.max_bytes:
            continue
        done.append((lv, entry, score))
        if settings.target_psnr is None or score >= settings.target_psnr:
            chosen = done[-1]
            break
    tiny = LEVELS[0]
    if (settings.target_psnr is None and chosen is not None and chosen[0] is not tiny and tiny in pool
            and len(pool) > 1):
        # The largest level that fits is not always the best: on some RGL files the wide mainNets
        # render worse than the latent (docs/size-knob.md). The latent entry costs a few seconds;
        # the one with the better CHECK score is stored.
        entry, score, dt = encode_level(obs, tiny, runtime, settings, source_file, name)
        seconds[tiny.name], scores[tiny.name] = dt, round(score, 2)
        if score > chosen[2]:
            chosen = (tiny, entry, score)
    if chosen is None:
        if not done:
            raise BrdfzError(f"no level's entry fits {settings.max_bytes} bytes", source_file or None)
        chosen = max(done, key=lambda d: d[2])  # target missed: the best CHECK score
    lv, entry, score = chosen
    seconds["total"] = sum(seconds.values())
    res = EncodeResult(entry, seconds, int(len(obs)), choice=lv.name)
    res.level, res.level_scores = lv.name, scores
    return res
