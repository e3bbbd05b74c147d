"""The .brdfz archive format (spec/FORMAT.md, version 2.0): a strict reader of 2.x and 1.x files, the
canonical 2.0 writer, and the entries they hold (latent, mainNet, embedded model, unknown optional kinds).

    from brdfz.archive import Archive, LatentEntry, MainnetEntry, read_archive, write_archive
    arc = Archive([LatentEntry("gold", z, model.sha256, "npbrdf-zheng2021", {"errors": {"check_psnr": 50.2}})])
    write_archive(arc, "gold.brdfz")          # atomic; an existing file needs force=True
    arc = read_archive("gold.brdfz")          # strict: any deviation from the spec -> ArchiveError

The mainNet these entries store (features, evaluation, sizes) is :mod:`brdfz.mainnet`; how brdfz
stores what it encodes (float16 latents, compact metadata) is :mod:`brdfz.archive.storage`.
"""

from .container import Archive, read_archive, write_archive
from .entries import LatentEntry, MainnetEntry, ModelEntry, UnknownEntry, name_problem
from .errors import (
    ArchiveError, BadMagicError, ChecksumError, CompressionError, EntryNotFoundError, InvalidEntryError,
    InvalidFieldError, LimitError, MetadataError, ModelHashError, ReservedBitError, TrailingDataError,
    TruncatedError, UnknownKindError, UnsupportedVersionError,
)
from .layout import MAGIC, VERSION_MAJOR, VERSION_MINOR
from .metadata import METADATA_SCHEMA, validate_metadata
from .v2 import encode_entry, entry_size

FORMAT_VERSION = f"{VERSION_MAJOR}.{VERSION_MINOR}"

__all__ = [
    "Archive", "LatentEntry", "MainnetEntry", "ModelEntry", "UnknownEntry", "read_archive", "write_archive",
    "entry_size", "encode_entry", "name_problem", "METADATA_SCHEMA", "validate_metadata", "MAGIC",
    "FORMAT_VERSION", "ArchiveError", "BadMagicError", "ChecksumError", "CompressionError",
    "EntryNotFoundError", "InvalidEntryError", "InvalidFieldError", "LimitError", "MetadataError",
    "ModelHashError", "ReservedBitError", "TrailingDataError", "TruncatedError", "UnknownKindError",
    "UnsupportedVersionError",
]
