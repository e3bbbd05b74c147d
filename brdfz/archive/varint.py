"""Unsigned LEB128 variable-length integers of format 2.0 (spec/FORMAT.md section 2): 7 bits per
byte, least significant group first, bit 7 set on every byte but the last; at most 4 bytes (values
below 2^28) and minimal (a multi-byte varint does not end with a 0x00 byte)."""

from __future__ import annotations

from .layout import MAX_VARINT_BYTES


def encode_varint(value: int) -> bytes:
    if not 0 <= value < 1 << (7 * MAX_VARINT_BYTES):
        raise ValueError(f"varint value {value} out of range (0 to 2^28 - 1)")
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


class VarintError(ValueError):
    """A malformed varint: ``truncated`` is True when the data ended inside it."""

    def __init__(self, message: str, truncated: bool = False):
        super().__init__(message)
        self.truncated = truncated


def decode_varint(view, pos: int) -> tuple[int, int]:
    """(value, position after it) of the varint at ``view[pos]``; VarintError if malformed."""
    value = 0
    for i in range(MAX_VARINT_BYTES):
        if pos + i >= len(view):
            raise VarintError("the data ends inside a varint", truncated=True)
        byte = view[pos + i]
        value |= (byte & 0x7F) << (7 * i)
        if not byte & 0x80:
            if i and byte == 0:
                raise VarintError("non-minimal varint (ends with a 0x00 byte)")
            return value, pos + i + 1
    raise VarintError(f"varint longer than {MAX_VARINT_BYTES} bytes")
