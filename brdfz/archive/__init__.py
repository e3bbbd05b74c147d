"""The .brdfz archive format (spec/FORMAT.md, version 1.0): reader, writer and reference evaluation.

    from brdfz.archive import Archive, LatentEntry, MainnetEntry, ModelEntry, read_archive, write_archive
    arc = Archive([LatentEntry("gold", z, model.sha256, "brdfz-np-7d-v1", {"source_format": "merl"})])
    write_archive(arc, "gold.brdfz")          # atomic; an existing file needs force=True
    arc = read_archive("gold.brdfz")          # strict: any deviation from the spec -> ArchiveError
"""

from .codec import encode_entry, entry_size
from .container import Archive, read_archive, write_archive
from .entries import LatentEntry, MainnetEntry, ModelEntry, UnknownEntry, name_problem
from .errors import (
    ArchiveError, BadMagicError, ChecksumError, CompressionError, EntryNotFoundError, InvalidEntryError,
    InvalidFieldError, LimitError, MetadataError, ModelHashError, ReservedBitError, TrailingDataError,
    TruncatedError, UnknownKindError, UnsupportedVersionError,
)
from .layout import MAGIC, VERSION_MAJOR, VERSION_MINOR
from .mainnet import (
    DEFAULT_WIDTHS, mainnet_brdf, mainnet_eval, mainnet_features, map_output, unmap_output,
)
from .metadata import METADATA_SCHEMA, validate_metadata

FORMAT_VERSION = f"{VERSION_MAJOR}.{VERSION_MINOR}"

__all__ = [
    "Archive", "LatentEntry", "MainnetEntry", "ModelEntry", "UnknownEntry", "read_archive", "write_archive",
    "entry_size", "encode_entry", "name_problem", "mainnet_features", "mainnet_eval", "unmap_output",
    "map_output", "mainnet_brdf", "DEFAULT_WIDTHS", "METADATA_SCHEMA", "validate_metadata", "MAGIC",
    "FORMAT_VERSION", "ArchiveError", "BadMagicError", "ChecksumError", "CompressionError",
    "EntryNotFoundError", "InvalidEntryError", "InvalidFieldError", "LimitError", "MetadataError",
    "ModelHashError", "ReservedBitError", "TrailingDataError", "TruncatedError", "UnknownKindError",
    "UnsupportedVersionError",
]
