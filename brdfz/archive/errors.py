"""Typed errors of the archive reader and writer (spec/FORMAT.md, section "Errors").

Every error a decoder raises on a malformed file is an :class:`ArchiveError`, itself a
:class:`brdfz.errors.FormatError`: callers that only want "is this file usable?" catch
``FormatError``; tools that want the reason catch the subclass. The message names the entry
(by index, and by name once its name is known to be intact) and the byte offset.
"""

from __future__ import annotations

from ..errors import BrdfzError, FormatError, UnsupportedError


class ArchiveError(FormatError):
    """Base class: the bytes are not a valid brdfz archive (spec section "Errors")."""

    def __init__(self, message: str, path: str | None = None, offset: int | None = None):
        self.offset = offset
        super().__init__(message, path)


class BadMagicError(ArchiveError):
    """The file does not start with the brdfz magic number."""


class TruncatedError(ArchiveError):
    """The file ends before a structure it declares (header, entry, count of entries)."""


class UnsupportedVersionError(ArchiveError, UnsupportedError):
    """Version_Major is not 1."""


class ChecksumError(ArchiveError):
    """A check value (CRC-32) does not match: the file is corrupt."""


class ReservedBitError(ArchiveError):
    """A reserved flag bit is set."""


class LimitError(ArchiveError):
    """A declared size or count exceeds a limit of the spec (checked before allocating)."""


class UnknownKindError(ArchiveError):
    """An entry of an unknown kind without the Optional flag."""


class InvalidFieldError(ArchiveError):
    """A field holds a value the spec forbids (name, dimension, dtype, widths, NaN, sizes...)."""


class TrailingDataError(ArchiveError):
    """Bytes after the last entry, or after a zstd frame inside a field."""


class CompressionError(ArchiveError):
    """A zstd frame is malformed, lacks a required header field, or fails its content checksum."""


class MetadataError(ArchiveError):
    """Metadata is not strict UTF-8 JSON, not an object, or does not match the metadata schema."""


class ModelHashError(ArchiveError):
    """An embedded model's bytes do not hash to its stored SHA-256."""


class InvalidEntryError(ArchiveError, ValueError):
    """Writer side: an entry or archive cannot be written (bad name, shape, duplicate, limit...)."""


class EntryNotFoundError(BrdfzError, LookupError):
    """No entry of that name in the archive."""

    def __str__(self) -> str:  # LookupError would otherwise be fine; keep BrdfzError's format
        return f"{self.path}: {self.message}" if self.path else self.message


__all__ = [
    "ArchiveError", "BadMagicError", "TruncatedError", "UnsupportedVersionError", "ChecksumError",
    "ReservedBitError", "LimitError", "UnknownKindError", "InvalidFieldError", "TrailingDataError",
    "CompressionError", "MetadataError", "ModelHashError", "InvalidEntryError", "EntryNotFoundError",
]
