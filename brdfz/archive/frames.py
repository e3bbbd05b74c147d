"""zstd frames of the archive format (spec/FORMAT.md section 8): writing one, checking a frame's
header before anything is decompressed, and decompressing with the output capped at the declared size."""

from __future__ import annotations

from dataclasses import dataclass

import zstandard as zstd

from . import layout as L
from .errors import CompressionError, InvalidFieldError, LimitError, TrailingDataError



def compress(data: bytes, level: int = L.ZSTD_LEVEL) -> bytes:
    """One zstd frame with Frame_Content_Size and Content_Checksum, no dictionary id."""
    c = zstd.ZstdCompressor(level=level, write_checksum=True, write_content_size=True, write_dict_id=False)
    return c.compress(data)


@dataclass
class Frame:
    view: memoryview
    size: int  # declared Frame_Content_Size
    what: str


def frame_header(view: memoryview, what: str, limit: int, where: str, expected: int | None = None) -> Frame:
    """Check a zstd frame's header (pass 1). Nothing is decompressed."""
    head = bytes(view[:18])  # a frame header is at most 18 bytes
    if len(head) < 4 or head[:4] != L.ZSTD_MAGIC:
        raise CompressionError(f"{where}: {what} is not a zstd frame (bad frame magic)")
    try:
        fp = zstd.get_frame_parameters(head)
    except zstd.ZstdError as e:
        raise CompressionError(f"{where}: {what}: invalid zstd frame header ({e})") from None
    if fp.content_size == zstd.CONTENTSIZE_UNKNOWN:
        raise CompressionError(f"{where}: {what}: zstd frame lacks Frame_Content_Size")
    if not fp.has_checksum:
        raise CompressionError(f"{where}: {what}: zstd frame lacks Content_Checksum")
    if fp.dict_id != 0:
        raise CompressionError(f"{where}: {what}: zstd frame needs a dictionary ({fp.dict_id})")
    if fp.window_size > L.MAX_WINDOW_BYTES:
        raise LimitError(f"{where}: {what}: zstd Window_Size {fp.window_size} exceeds the limit {L.MAX_WINDOW_BYTES}")
    if fp.content_size > limit:
        raise LimitError(f"{where}: {what}: declared size {fp.content_size} exceeds the limit {limit}")
    if expected is not None and fp.content_size != expected:
        raise InvalidFieldError(
            f"{where}: {what} size mismatch: zstd frame declares {fp.content_size} bytes, the entry needs {expected}"
        )
    return Frame(view, int(fp.content_size), what)


def decompress(frame: Frame, where: str) -> bytes:
    dobj = zstd.ZstdDecompressor(max_window_size=L.MAX_WINDOW_BYTES).decompressobj()
    try:
        out = dobj.decompress(bytes(frame.view))
    except zstd.ZstdError as e:
        raise CompressionError(f"{where}: {frame.what}: corrupt zstd frame ({e})") from None
    if not dobj.eof:
        raise CompressionError(f"{where}: {frame.what}: truncated zstd frame")
    if dobj.unused_data:
        raise TrailingDataError(f"{where}: {frame.what}: {len(dobj.unused_data)} trailing bytes after the zstd frame")
    if len(out) != frame.size:  # libzstd enforces this too
        raise CompressionError(f"{where}: {frame.what}: zstd frame decoded to {len(out)} bytes, declares {frame.size}")
    return out
