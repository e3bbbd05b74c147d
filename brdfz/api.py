"""The Python API for pipelines: open an archive, find entries by name, decode and evaluate them,
encode new ones, edit the archive and save it.

    import brdfz
    lib = brdfz.open("library.brdfz")
    gold = lib["gold-paint"]            # EntryNotFoundError (a LookupError) if there is none
    rgb = gold.table()                  # (90, 90, 180, 3) f_r, NaN below the horizon
    f = gold.eval(wi, wo)               # (N, 3) f_r for unit directions (N, 3)
    lib.add(brdfz.encode("steel.bsdf"))
    lib.save()                          # back into library.brdfz, under its lock

Everything here is a thin layer over ``brdfz.archive`` (the format), ``brdfz.codec`` (encoding),
``brdfz.runtime.entry_table`` (decoding) and ``brdfz.render.material`` (evaluation at directions); errors are those of
:mod:`brdfz.errors` and :mod:`brdfz.archive.errors`, each naming the file or entry at fault.
"""

from __future__ import annotations

import builtins
import os

import numpy as np

from .archive.container import Archive as _Container
from .archive.container import read_archive
from .archive.entries import DEFAULT_LATENT_DTYPE, ENTRY_TYPES
from .archive.lock import DEFAULT_WAIT_SECONDS
from .archive.storage import DEFAULT_MAINNET_DTYPE, DEFAULT_METADATA, save_archive, stored_form, update_library
from .brdf import MerlTable, Observations
from .errors import BrdfzError, FormatError, OutputExistsError

MODES = ("latent", "mainnet")

__all__ = ["Archive", "Entry", "MODES", "encode", "encode_settings", "load_model", "open"]


class Entry:
    """One entry of an archive: ``name``, ``kind`` ("latent", "mainnet", "model" or the kind of an
    unknown optional entry), ``metadata`` (a dict), and for BRDF entries :meth:`table` and
    :meth:`eval`. ``raw`` is the ``brdfz.archive`` entry it wraps (``z``, ``layers``, ...)."""

    def __init__(self, raw, archive: _Container | None = None):
        if isinstance(raw, Entry):
            raw, archive = raw.raw, archive or raw._archive
        if not isinstance(raw, ENTRY_TYPES):
            raise BrdfzError(f"not an archive entry: {raw!r}")
        self.raw = raw
        self._archive = archive  # where an embedded decoder may be
        self._table: MerlTable | None = None
        self._brdf = None
        self.encoding: dict | None = None  # set by encode(): what the encoder did

    @property
    def name(self) -> str:
        return self.raw.name

    @property
    def kind(self) -> str:
        return self.raw.kind

    @property
    def metadata(self) -> dict:
        return self.raw.metadata

    @property
    def is_brdf(self) -> bool:
        return self.kind in MODES

    def merl_table(self, model: str | None = None, progress=None) -> MerlTable:
        """The decoded dense MERL table (:class:`brdfz.MerlTable`, kept for later calls).

        A latent entry is decoded by the model whose ID it stores (embedded in the archive, or
        shipped); ``model`` (a model folder or shipped name) names another copy of it, and
        ``progress`` (a callable taking a count of bins) follows a latent decode."""
        if self._table is not None and model is None:
            return self._table
        from .runtime.entry_table import decode_entry

        self._require_brdf("decode")
        table = decode_entry(self.raw, self._archive, load_model(model) if model else None, progress=progress)
        if model is None:
            self._table = table
        return table

    def table(self) -> np.ndarray:
        """f_r (1/sr) on the MERL grid: float32 (90, 90, 180, 3) (theta_h, theta_d, phi_d, RGB), NaN
        below the horizon: what ``brdfz decode --format npy`` writes. A latent entry decodes in seconds
        (the shared decoder at 1.1 million bins) the first time."""
        return self.merl_table().rgb.astype(np.float32)

    def eval(self, wi, wo) -> np.ndarray:
        """f_r (N, 3) float64 for unit directions ``wi``, ``wo`` (N, 3) in the local frame (normal +z),
        0 where either is at or below the horizon. A mainnet entry evaluates its own network at each
        pair; a latent entry interpolates its decoded table trilinearly (``brdfz.render.material``)."""
        if self._brdf is None:
            from .render.material import MainnetBrdf, TableBrdf

            self._require_brdf("evaluate")
            if self.kind == "mainnet":
                self._brdf = MainnetBrdf(self.raw)
            else:
                self._brdf = TableBrdf(self.merl_table(), "latent", name=self.name)
        return self._brdf.eval(wi, wo)

    def _require_brdf(self, what: str) -> None:
        if not self.is_brdf:
            raise BrdfzError(f"entry {self.name!r} is a {self.kind} entry, not a BRDF: nothing to {what}")

    def __eq__(self, other):
        return isinstance(other, Entry) and self.raw == other.raw

    def __hash__(self):
        return hash(self.raw)

    def __repr__(self):
        return f"<brdfz.Entry {self.name!r} ({self.kind})>"


class Archive:
    """An archive in memory: entries by name (``archive[name]``, ``names()``, iteration in file order,
    ``len``, ``in``), edited with :meth:`add` and :meth:`remove`, written with :meth:`save`.

    ``Archive()`` is a new, empty archive; :func:`open` reads one. ``path`` is the file it was read
    from or last saved to."""

    def __init__(self, entries=(), path: str | None = None):
        self._archive = entries if isinstance(entries, _Container) else _Container()
        self.path = path
        self._edits: list[tuple] = []  # ("add", raw, replace) / ("remove", name), replayed by save()
        if not isinstance(entries, _Container):
            for e in entries:
                self.add(e)

    # ---- reading
    def names(self) -> list[str]:
        return self._archive.names()

    def __getitem__(self, name: str) -> Entry:
        return Entry(self._archive[name], self._archive)  # EntryNotFoundError if there is none

    def get(self, name: str, default=None):
        raw = self._archive.get(name)
        return default if raw is None else Entry(raw, self._archive)

    def __iter__(self):
        return (Entry(e, self._archive) for e in self._archive.entries)

    def __len__(self) -> int:
        return len(self._archive)

    def __contains__(self, name) -> bool:
        return name in self._archive

    def brdfs(self) -> list[Entry]:
        """The BRDF entries (latent and mainnet), in file order."""
        return [e for e in self if e.is_brdf]

    @property
    def container(self) -> _Container:
        """The :class:`brdfz.archive.Archive` underneath (format-level access)."""
        return self._archive

    # ---- editing
    def add(self, entry, replace: bool = False) -> Entry:
        """Append ``entry`` (an :class:`Entry` or a ``brdfz.archive`` entry). A name already present
        raises :class:`~brdfz.archive.errors.InvalidEntryError` unless ``replace`` (kept in place)."""
        raw = entry.raw if isinstance(entry, Entry) else entry
        self._archive.add(raw, replace=replace)
        self._edits.append(("add", raw, replace))
        return Entry(raw, self._archive)

    def remove(self, name: str) -> Entry:
        """Remove and return the entry called ``name`` (:class:`~brdfz.archive.errors.EntryNotFoundError`
        if there is none)."""
        raw = self._archive.remove(name)
        self._edits.append(("remove", name))
        return Entry(raw, self._archive)

    def to_bytes(self) -> bytes:
        """The archive as brdfz writes it (format 2.0, canonical: the same entries give the same bytes)."""
        return self._archive.to_bytes()

    def save(self, path=None, overwrite: bool = False, wait: float = DEFAULT_WAIT_SECONDS) -> "Archive":
        """Write the archive atomically (temporary file, fsync, rename), as the CLI does.

        Saved to the file it was read from (``path`` left out, or the same file): the edits made since
        (adds, removes) are applied to the library *as it is now*, under its lock (the read-modify-
        write of :func:`brdfz.archive.storage.update_library`), so entries another writer added
        meanwhile are kept; this archive then holds the result. Saved elsewhere: a new file, or, with
        ``overwrite=True``, a whole replacement of an existing one (else
        :class:`~brdfz.errors.OutputExistsError`). Waits up to ``wait`` seconds for another writer's
        lock (:class:`~brdfz.archive.lock.LockTimeoutError`)."""
        target = self.path if path is None else os.fspath(path)
        if target is None:
            raise BrdfzError("this archive was never read or saved: give save() a path")
        if self.path is not None and os.path.exists(target) and _same_file(target, self.path):
            edits = list(self._edits)
            written = update_library(target, lambda lib: _replay(lib, edits), wait=wait, create=False)
        else:
            if os.path.exists(target) and not overwrite:
                raise OutputExistsError("already exists; pass overwrite=True to replace it", target)
            save_archive(self._archive, target, force=overwrite, wait=wait)
            written = self._archive
        self._archive, self.path, self._edits = written, target, []
        return self

    def __repr__(self):
        where = f" {self.path!r}" if self.path else ""
        return f"<brdfz.Archive{where}: {len(self)} entries>"


def _replay(lib: _Container, edits) -> None:
    for edit in edits:
        if edit[0] == "add":
            lib.add(edit[1], replace=edit[2])
        else:
            lib.remove(edit[1])


def _same_file(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.abspath(a) == os.path.abspath(b)


def open(path) -> Archive:  # noqa: A001 - brdfz.open, as in gzip.open and zipfile
    """Read and fully validate the archive at ``path`` (``"-"``: standard input): a malformed file raises a
    :class:`~brdfz.archive.errors.ArchiveError` (a :class:`~brdfz.errors.FormatError`) naming the file,
    the entry and the byte offset; a missing or unreadable one a :class:`~brdfz.errors.BrdfzError`."""
    path = os.fspath(path)
    return Archive(read_archive(path), path=None if path == "-" else path)


def load_model(model: str | None = None, mode: str = "latent"):
    """The model :func:`encode` uses, loaded once per process (loading an ONNX model takes a while;
    pipelines encode many inputs): a shipped model's name or a model folder, or ``None`` for
    ``mode``'s default. A missing or broken model raises :class:`~brdfz.errors.ModelError`."""
    from .runtime.model import load_model as load

    return load(model, mode)


def _observations(source, name: str | None, filename: str | None) -> tuple[Observations, str]:
    """(observations, source file name or "") of a path, a file's bytes, a MERL table or observations."""
    from .formats import load_observations

    if isinstance(source, Observations):
        return source, ""
    if isinstance(source, MerlTable):
        return source.to_observations(), ""
    if isinstance(source, np.ndarray):
        return MerlTable.from_rgb(source, name=name or "").to_observations(), ""  # FormatError if not a table
    if isinstance(source, (bytes, bytearray, memoryview)):
        label = filename or "-"
        try:
            return load_observations(label, bytes(source)), label
        except BrdfzError as e:
            raise type(e)(e.message, e.path or label) from None
    if isinstance(source, (str, os.PathLike)):
        path = os.fspath(source)
        try:
            with builtins.open(path, "rb") as f:
                data = f.read()
        except OSError as e:
            raise FormatError(f"cannot read: {e.strerror or e}", path) from None
        try:
            return load_observations(path, data), path
        except BrdfzError as e:
            raise type(e)(e.message, e.path or path) from None
    raise BrdfzError(f"cannot encode a {type(source).__name__}: give a file path (MERL .binary, RGL .bsdf), "
                     "a file's bytes, a (90, 90, 180, 3) f_r array, a MerlTable or Observations")


def encode_settings(mode: str = "latent", *, level: str | None = None, max_bytes: int | None = None,
                    target_psnr: float | None = None, refine: bool = True, iterations: int | None = None,
                    refine_objective: str | None = None, correction: bool | None = None,
                    mainnet_dtype: str = DEFAULT_MAINNET_DTYPE, finetune_steps: int | None = None,
                    fraction: float = 1.0, seed: int = 0):
    """The encoder settings (:class:`brdfz.codec.EncodeSettings`) that :func:`encode` uses for these
    arguments, checked: contradictory ones raise :class:`~brdfz.errors.BrdfzError`."""
    from .codec import EncodeSettings
    from .levels import LEVEL_NAMES
    from .runtime.mainnet.input_fit import DEFAULT_FINETUNE_STEPS

    if mode not in MODES:
        raise BrdfzError(f"unknown mode {mode!r} (one of {', '.join(MODES)})")
    if correction and mode != "latent":
        raise BrdfzError("correction is for latent entries (mode='latent')")
    knob = level is not None or max_bytes is not None or target_psnr is not None
    if knob and mode != "latent":
        raise BrdfzError("level, max_bytes and target_psnr choose the representation: leave mode at its default")
    if level is not None and (max_bytes is not None or target_psnr is not None):
        raise BrdfzError("level names one level; max_bytes/target_psnr choose one: give either")
    if level is not None and level not in LEVEL_NAMES:
        raise BrdfzError(f"unknown level {level!r} (one of {', '.join(LEVEL_NAMES)})")
    return EncodeSettings(mode=mode, refine=refine, refine_iterations=iterations, refine_objective=refine_objective,
                          correction=(mode == "latent") if correction is None else correction, fraction=fraction,
                          seed=seed, mainnet_dtype=mainnet_dtype,
                          finetune_steps=DEFAULT_FINETUNE_STEPS if finetune_steps is None else finetune_steps,
                          level=level, max_bytes=max_bytes, target_psnr=target_psnr,
                          # a level's own fine-tuning steps unless some are asked for
                          level_steps=finetune_steps if knob else None)


def encode(source, mode: str = "latent", *, name: str | None = None, level: str | None = None,
           max_bytes: int | None = None, target_psnr: float | None = None, refine: bool = True,
           iterations: int | None = None, refine_objective: str | None = None, correction: bool | None = None,
           mainnet_dtype: str = DEFAULT_MAINNET_DTYPE, finetune_steps: int | None = None,
           latent_dtype: str = DEFAULT_LATENT_DTYPE, metadata: str = DEFAULT_METADATA, fraction: float = 1.0,
           seed: int = 0, model: str | None = None, filename: str | None = None) -> Entry:
    """Encode one BRDF into an entry, as ``brdfz encode`` does (the CLI calls this; same defaults,
    same bytes).

    ``source``: a MERL ``.binary`` or RGL ``.bsdf`` path, the bytes of such a file (``filename``
    names them in errors and in full metadata; the format is recognised from the bytes), a float
    (90, 90, 180, 3) f_r array (NaN or negative = not measured), a :class:`brdfz.MerlTable` or
    :class:`brdfz.Observations`.

    ``mode``: "latent" (7 numbers for the shipped decoder, seconds) or "mainnet" (a standalone
    network of about 2.5 KB, ``finetune_steps`` of fine-tuning per candidate fit, 1,500 by default). The size knob
    (docs/size-knob.md) instead picks the representation: ``level`` ("tiny", "small", "default",
    "large", "max"), or the best level whose one-entry file fits ``max_bytes``, and/or the smallest
    whose CHECK renders reach ``target_psnr`` dB. ``refine``/``iterations``/``refine_objective``:
    the latent's refinement; ``correction``: latent+ (a 12-byte gain/offset kept when it renders
    better; latent mode's default). ``name`` defaults to the file name without its extension
    ("brdf" for arrays). ``metadata``: "compact" (error estimates only) or "full" (provenance too);
    ``latent_dtype``: "float16" or "float32"; ``fraction``: keep only this random fraction of the
    observations; ``model``: a shipped model's name or a model folder.

    The returned entry's :attr:`Entry.encoding` says what the encoder did (observations, seconds
    per stage, the candidates it weighed with their CHECK scores, the level it chose)."""
    from .levels import encode_at_level

    settings = encode_settings(mode, level=level, max_bytes=max_bytes, target_psnr=target_psnr, refine=refine,
                               iterations=iterations, refine_objective=refine_objective, correction=correction,
                               mainnet_dtype=mainnet_dtype, finetune_steps=finetune_steps, fraction=fraction,
                               seed=seed)
    obs, source_file = _observations(source, name, filename)
    result = encode_at_level(obs, load_model(model, mode), settings, source_file=source_file, name=name)
    entry = Entry(stored_form(result.entry, metadata, latent_dtype))
    entry.encoding = _encoding_report(result)
    return entry


def _encoding_report(result) -> dict:
    report = {"observations": result.n_observations,
              "seconds": {k: round(v, 4) for k, v in result.seconds.items()}}
    if result.candidates:
        report.update(kept=result.choice, check_psnr=result.candidates)
    if result.level:  # the size knob: the level stored, and the CHECK score of each level tried
        report.update(level=result.level, level_check_psnr=result.level_scores)
        if result.fallbacks:
            report["fallbacks"] = result.fallbacks
    return report
