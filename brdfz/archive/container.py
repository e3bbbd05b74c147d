"""The in-memory archive: an ordered list of uniquely named entries, read and written per the spec."""

from __future__ import annotations

import os
import sys

from ..errors import BrdfzError
from ..fileio import atomic_output
from . import layout as L
from .entries import ENTRY_TYPES, LatentEntry, MainnetEntry, ModelEntry, UnknownEntry
from .errors import (
    ArchiveError, BadMagicError, EntryNotFoundError, InvalidEntryError, LimitError, TruncatedError,
    UnsupportedVersionError,
)
from .records import Decoded
from .v1 import decode_v1
from .v2 import decode_v2, encode_archive, entry_size

_MISSING = object()


def decode_archive(data, path: str = "<bytes>") -> Decoded:
    """Decode a file of any version this reader reads (1.x: ``v1``, 2.x: ``v2``); an ArchiveError
    names ``path``."""
    try:
        return _decode(memoryview(data).cast("B"))
    except ArchiveError as e:
        if e.path is None:
            e.path = path
            e.args = (f"{path}: {e.message}",)
        raise


def _decode(mv: memoryview) -> Decoded:
    n = len(mv)
    if n > L.MAX_FILE_SIZE:
        raise LimitError(f"file is {n} bytes, the limit is {L.MAX_FILE_SIZE}")
    k = min(n, len(L.MAGIC))
    if bytes(mv[:k]) != L.MAGIC[:k]:
        raise BadMagicError("not a brdfz archive (bad magic number)", offset=0)
    if n < 10:
        raise TruncatedError(f"truncated file header ({n} of {L.FILE_HEADER_SIZE} bytes)", offset=n)
    major, minor = mv[8], mv[9]
    if major not in L.READ_MAJORS:
        raise UnsupportedVersionError(
            f"unsupported version {major}.{minor} (this reader reads versions 1.x and 2.x)", offset=8
        )
    return decode_v2(mv) if major == 2 else decode_v1(mv)


class Archive:
    """Entries in file order. Names are unique; at most one embedded model per SHA-256.

    ``version`` is the (major, minor) read from a file; writing always produces version 2.0 (a 1.x
    file, or a library mixing entries read from both, is rewritten whole into 2.0).
    Entries of unknown optional kinds read from a file are kept (``UnknownEntry``) and written back.
    """

    def __init__(self, entries=(), version: tuple[int, int] = (L.VERSION_MAJOR, L.VERSION_MINOR)):
        self.entries: list = []
        self.version = tuple(version)
        self.sizes: list[int] | None = None  # bytes per entry as read from a file
        self.header_size: int | None = None  # bytes of the file header as read
        for e in entries:
            self.add(e)

    # ---- reading and writing
    def to_bytes(self) -> bytes:
        self._check()
        return encode_archive(self.entries)

    @classmethod
    def from_bytes(cls, data, path: str = "<bytes>") -> "Archive":
        d = decode_archive(data, path=path)
        arc = cls.__new__(cls)
        arc.entries = _one_name_per_model(d.entries)
        arc.version = d.version
        arc.sizes = d.sizes
        arc.header_size = d.header_size
        return arc

    # ---- queries
    def names(self) -> list[str]:
        return [e.name for e in self.entries]

    def get(self, name: str, default=None):
        """The entry called ``name``, or ``default`` (None) if there is none (like ``dict.get``)."""
        for e in self.entries:
            if e.name == name:
                return e
        return default

    def __getitem__(self, name: str):
        """The entry called ``name``; EntryNotFoundError (a LookupError) if there is none."""
        e = self.get(name, _MISSING)
        if e is _MISSING:
            raise EntryNotFoundError(f"entry {name!r} not found")
        return e

    def latents(self) -> list[LatentEntry]:
        return [e for e in self.entries if isinstance(e, LatentEntry)]

    def mainnets(self) -> list[MainnetEntry]:
        return [e for e in self.entries if isinstance(e, MainnetEntry)]

    def models(self) -> list[ModelEntry]:
        return [e for e in self.entries if isinstance(e, ModelEntry)]

    def unknown(self) -> list[UnknownEntry]:
        return [e for e in self.entries if isinstance(e, UnknownEntry)]

    def model_for(self, latent: LatentEntry) -> ModelEntry | None:
        """The embedded model that decodes ``latent`` (matched by SHA-256), if any."""
        for m in self.models():
            if latent.matches_model(m.sha256):
                return m
        return None

    def is_self_contained(self) -> bool:
        return all(self.model_for(z) is not None for z in self.latents())

    def entry_sizes(self) -> list[int]:
        """Bytes each entry's record takes in the written file (header, name, compact metadata, body,
        check); shared header costs: :mod:`brdfz.archive.sizes`."""
        return [entry_size(e) for e in self.entries]

    def __len__(self):
        return len(self.entries)

    def __iter__(self):
        return iter(self.entries)

    def __contains__(self, name):
        return any(e.name == name for e in self.entries)

    def __eq__(self, other):
        return isinstance(other, Archive) and self.entries == other.entries

    def __repr__(self):
        return f"Archive({len(self.entries)} entries: {', '.join(map(repr, self.names()[:5]))}{'...' if len(self) > 5 else ''})"

    # ---- edits
    def add(self, entry, replace: bool = False) -> None:
        """Append ``entry``; an entry of the same name is an error unless ``replace`` (kept in place)."""
        if not isinstance(entry, ENTRY_TYPES):
            raise InvalidEntryError(f"not an archive entry: {entry!r}")
        at = next((i for i, e in enumerate(self.entries) if e.name == entry.name), None)
        if at is not None and not replace:
            raise InvalidEntryError(f"entry {entry.name!r} already exists")
        if isinstance(entry, ModelEntry):
            for i, m in enumerate(self.entries):
                if isinstance(m, ModelEntry) and m.sha256 == entry.sha256 and i != at:
                    raise InvalidEntryError(f"model {entry.name!r} is already embedded as {m.name!r} (same SHA-256)")
        if at is None:
            if len(self.entries) >= L.MAX_ENTRIES:
                raise InvalidEntryError(f"an archive holds at most {L.MAX_ENTRIES} entries")
            self.entries.append(entry)
        else:
            self.entries[at] = entry
        self.sizes = self.header_size = None

    def remove(self, name: str):
        """Remove and return the entry called ``name`` (EntryNotFoundError if none)."""
        for i, e in enumerate(self.entries):
            if e.name == name:
                self.sizes = None
                return self.entries.pop(i)
        raise EntryNotFoundError(f"entry {name!r} not found")

    def _check(self) -> None:
        seen, hashes = set(), set()
        for e in self.entries:  # the list is public: re-check what add() guarantees
            if e.name in seen:
                raise InvalidEntryError(f"duplicate entry name {e.name!r}")
            seen.add(e.name)
            if isinstance(e, ModelEntry):
                if e.sha256 in hashes:
                    raise InvalidEntryError(f"model {e.name!r}: another model entry has the same SHA-256")
                hashes.add(e.sha256)


def read_archive(path: str) -> Archive:
    """Read and fully validate an archive; ``"-"`` reads stdin. Errors name ``path``."""
    label = "<stdin>" if path == "-" else path
    try:
        if path == "-":
            data = sys.stdin.buffer.read(L.MAX_FILE_SIZE + 1)
        else:
            size = os.stat(path).st_size
            if size > L.MAX_FILE_SIZE:
                raise LimitError(f"file is {size} bytes, the limit is {L.MAX_FILE_SIZE}", path)
            with open(path, "rb") as f:
                data = f.read(L.MAX_FILE_SIZE + 1)
    except OSError as e:
        raise BrdfzError(f"cannot read: {e.strerror or e}", label) from None
    return Archive.from_bytes(data, path=label)


def write_archive(archive: Archive, path: str, force: bool = False) -> None:
    """Write atomically (temp file + rename); an existing ``path`` needs ``force``. ``"-"`` is stdout."""
    data = archive.to_bytes()  # encode first: a failure leaves nothing behind
    if path == "-" and sys.stdout.isatty():
        raise BrdfzError("refusing to write a binary archive to a terminal (use -o FILE or a pipe)", "<stdout>")
    try:
        with atomic_output(path, force=force) as f:
            f.write(data)
    except OSError as e:
        raise BrdfzError(f"cannot write: {e.strerror or e}", path) from None


def _one_name_per_model(entries):
    """Latent entries of one model ID carry one model name: the first non-empty one among them.

    Format 2.0 names each model once (its model table); a 1.x file names the model in every entry
    and may disagree with itself (names are for people, the ID identifies the model). Reading both
    the same way keeps a 1.x archive stable when it is rewritten as 2.0 (``brdfz add``/``rm``).
    """
    from .entries import LatentEntry

    names: dict = {}
    for e in entries:
        if isinstance(e, LatentEntry) and e.model_name:
            names.setdefault(e.model_id, e.model_name)
    for e in entries:
        if isinstance(e, LatentEntry) and e.model_id in names:
            e.model_name = names[e.model_id]
    return entries
