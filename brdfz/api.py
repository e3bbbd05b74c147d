"""The Python API for pipelines: open an archive, find entries by name, decode and evaluate them,
encode new ones, edit the archive and save it.

    import brdfz
    lib = brdfz.open("library.brdfz")
    gold = lib["gold-paint"]            # EntryNotFoundError (a LookupError) if there is none
    rgb = gold.table()                  # (90, 90, 180, 3) f_r, NaN below the horizon
    f = gold.eval(wi, wo)               # (N, 3) f_r for unit directions (N, 3)
    lib.add(brdfz.encode("steel.bsdf"))
    lib.save()                          # back into library.brdfz, under its lock

Everything here is a thin layer over ``brdfz.archive`` (the format), ``brdfz.codec`` (encoding and
decoding) and ``brdfz.render.material`` (evaluation at directions); errors are those of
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

__all__ = ["Archive", "Entry", "MODES", "encode", "open"]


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

    def merl_table(self) -> MerlTable:
        """The decoded dense MERL table (:class:`brdfz.MerlTable`, kept for later calls)."""
        if self._table is None:
            from .codec import decode_entry

            self._require_brdf("decode")
            self._table = decode_entry(self.raw, self._archive)
        return self._table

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
    """Read and fully validate the archive at ``path``: a malformed file raises a
    :class:`~brdfz.archive.errors.ArchiveError` (a :class:`~brdfz.errors.FormatError`) naming the file,
    the entry and the byte offset; a missing or unreadable one a :class:`~brdfz.errors.BrdfzError`."""
    path = os.fspath(path)
    return Archive(read_archive(path), path=path)


_RUNTIMES: dict = {}


def _runtime(model, mode: str):
    from .runtime.model import NPRuntime, default_model

    key = (model, mode)
    if key not in _RUNTIMES:  # loading an ONNX model takes a while; pipelines encode many inputs
        _RUNTIMES[key] = NPRuntime(model or (None if mode == "latent" else default_model(mode)))
    return _RUNTIMES[key]


def _observations(source, name: str | None) -> tuple[Observations, str]:
    """(observations, source file name or "") of a path, a MERL table (array or MerlTable) or observations."""
    if isinstance(source, Observations):
        return source, ""
    if isinstance(source, MerlTable):
        return source.to_observations(), ""
    if isinstance(source, np.ndarray):
        return MerlTable.from_rgb(source, name=name or "").to_observations(), ""  # FormatError if not a table
    if isinstance(source, (str, os.PathLike)):
        from .formats import load_observations

        path = os.fspath(source)
        try:
            with builtins.open(path, "rb") as f:
                data = f.read()
        except OSError as e:
            raise FormatError(f"cannot read: {e.strerror or e}", path) from None
        return load_observations(path, data), path
    raise BrdfzError(f"cannot encode a {type(source).__name__}: give a file path (MERL .binary, RGL .bsdf), "
                     "a (90, 90, 180, 3) f_r array, a MerlTable or Observations")


def encode(source, mode: str = "latent", *, name: str | None = None, refine: bool = True,
           correction: bool | None = None, mainnet_dtype: str = DEFAULT_MAINNET_DTYPE, finetune_steps: int = 1000,
           latent_dtype: str = DEFAULT_LATENT_DTYPE, metadata: str = DEFAULT_METADATA, seed: int = 0,
           model: str | None = None) -> Entry:
    """Encode one BRDF into an entry, as ``brdfz encode`` does (same defaults, same bytes).

    ``source``: a MERL ``.binary`` or RGL ``.bsdf`` path, a float (90, 90, 180, 3) f_r array (NaN or
    negative = not measured), a :class:`brdfz.MerlTable` or :class:`brdfz.Observations`. ``mode``:
    "latent" (7 numbers for the shipped decoder, seconds) or "mainnet" (a standalone network of about
    2.5 KB, ``finetune_steps`` of fine-tuning: minutes at the default 1,000). ``name`` defaults to the
    file name without its extension ("brdf" for arrays). ``metadata``: "compact" (error estimates
    only) or "full" (provenance too); ``latent_dtype``: "float16" or "float32"."""
    from .codec import EncodeSettings
    from .levels import encode_at_level

    if mode not in MODES:
        raise BrdfzError(f"unknown mode {mode!r} (one of {', '.join(MODES)})")
    if correction and mode != "latent":
        raise BrdfzError("correction is for latent entries (mode='latent')")
    obs, source_file = _observations(source, name)
    settings = EncodeSettings(mode=mode, refine=refine, correction=(mode == "latent") if correction is None else correction,
                              seed=seed, mainnet_dtype=mainnet_dtype, finetune_steps=finetune_steps)
    result = encode_at_level(obs, _runtime(model, mode), settings, source_file=source_file, name=name)
    return Entry(stored_form(result.entry, metadata, latent_dtype))

