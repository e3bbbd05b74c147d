"""Constants of the .brdfz archive format, version 1.0 (spec/FORMAT.md). Keep in sync with the spec."""

from __future__ import annotations

# --- File header -------------------------------------------------------------------------------
MAGIC = b"\x9eBRZ\r\n\x1a\n"  # 9E 42 52 5A 0D 0A 1A 0A (spec: "Magic number")
VERSION_MAJOR = 1
VERSION_MINOR = 0
FILE_HEADER_SIZE = 20  # magic 8, major 1, minor 1, flags 2, entry count 4, check 4
HEADER_FLAGS_UNUSED = 0x00FF  # readers ignore, writers write 0
HEADER_FLAGS_RESERVED = 0xFF00  # readers reject

# --- Entry record ------------------------------------------------------------------------------
ENTRY_HEADER_SIZE = 11  # kind 1, flags 1, name length 1, metadata length 4, body length 4
CHECK_SIZE = 4
MIN_ENTRY_SIZE = ENTRY_HEADER_SIZE + 1 + CHECK_SIZE  # a 1-byte name, nothing else

FLAG_OPTIONAL = 0x01
FLAG_METADATA_ZSTD = 0x02
ENTRY_FLAGS_UNUSED = 0x0C
ENTRY_FLAGS_RESERVED = 0xF0

KIND_LATENT = 1
KIND_MAINNET = 2
KIND_MODEL = 3
KIND_NAMES = {KIND_LATENT: "latent", KIND_MAINNET: "mainnet", KIND_MODEL: "model"}

# --- Kind bodies -------------------------------------------------------------------------------
LATENT_FIXED_SIZE = 34  # dim 1, model name length 1, sha256 32
MAINNET_ARCH_V1 = 1
DTYPE_CODES = {"float32": 1, "float16": 2, "int8": 3, "mixed": 4}  # mixed: format 2.0
DTYPE_NAMES = {v: k for k, v in DTYPE_CODES.items()}
DTYPE_SIZES = {"float32": 4, "float16": 2, "int8": 1, "mixed": 1}  # bytes per weight
MODEL_FORMAT_ONNX = 1
MODEL_FIXED_SIZE = 33  # format 1, sha256 32

ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"
ZSTD_LEVEL = 19  # writers' fixed level (determinism); readers accept any level

# --- Limits (spec: "Limits"); every one is checked before the memory it describes is allocated --
MAX_FILE_SIZE = 1 << 30  # 1 GiB
MAX_ENTRIES = 65536
MAX_NAME_BYTES = 255
MAX_METADATA_BYTES = 65536  # stored and decoded
MAX_METADATA_DEPTH = 32
MAX_LATENT_DIM = 64
MAX_MODEL_NAME_BYTES = 255
MAX_LAYERS = 32
MAX_WIDTH = 4096
MAX_PARAMS = 1_000_000
MAX_MODEL_BYTES = 64 << 20  # 64 MiB decoded
MAX_BODY_BYTES = (64 << 20) + (64 << 10)  # 64 MiB + 64 KiB stored
MAX_DECODED_TOTAL = 1 << 30  # sum of Frame_Content_Size over all zstd frames of a file
MAX_WINDOW_BYTES = 1 << 27  # zstd Window_Size
