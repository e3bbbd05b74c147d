"""Constants of the .brdfz archive format, versions 1.0 and 2.0 (spec/FORMAT.md). Keep in sync with the spec."""

from __future__ import annotations

# --- File header -------------------------------------------------------------------------------
MAGIC = b"\x9eBRZ\r\n\x1a\n"  # 9E 42 52 5A 0D 0A 1A 0A (spec: "Magic number")
VERSION_MAJOR = 2  # what writers write
VERSION_MINOR = 0
READ_MAJORS = (1, 2)  # what readers read (any minor of each)
FILE_HEADER_SIZE = 20  # 1.x: magic 8, major 1, minor 1, flags 2, entry count 4, check 4
HEADER_FLAGS_UNUSED = 0x00FF  # readers ignore, writers write 0
HEADER_FLAGS_RESERVED = 0xFF00  # readers reject

# --- 2.0 file header: magic 8, major 1, minor 1, flags 1, then varints Entry_Count, Model_Count,
# Metadata_Length, the model table, the metadata block, Header_Check 4
V2_FIXED_HEADER_SIZE = 11
V2_MIN_HEADER_SIZE = 18  # three 1-byte varints and the check
V2_HEADER_FLAG_METADATA_ZSTD = 0x01
V2_HEADER_FLAGS_UNUSED = 0x0E
V2_HEADER_FLAGS_RESERVED = 0xF0
MODEL_ID_SIZE = 16  # first 16 bytes of the model file's SHA-256
MAX_MODELS = 65536
MAX_LIBRARY_METADATA_BYTES = 1 << 24  # the 2.0 metadata block, stored and decoded (16 MiB)
MAX_VARINT_BYTES = 4  # values below 2^28

# --- 2.0 entry record: kind 1, flags 1, varints Name_Length, Metadata_Length, Body_Length, name,
# compact metadata, body, check 4
V2_MIN_ENTRY_SIZE = 1 + 1 + 3 + 1 + 4  # a 1-byte name, nothing else
V2_FLAG_COMPACT_METADATA = 0x02
V2_FLAG_JSON_METADATA = 0x04
V2_ENTRY_FLAGS_UNUSED = 0x08
V2_ENTRY_FLAGS_RESERVED = 0xF0
COMPACT_ITEM_SIZE = 3  # key u8, value f16
MAX_COMPACT_METADATA_BYTES = 255 * COMPACT_ITEM_SIZE
LATENT_DTYPE_CODES = {"float32": 1, "float16": 2}
LATENT_DTYPE_NAMES = {v: k for k, v in LATENT_DTYPE_CODES.items()}
LATENT_DTYPE_SIZES = {"float32": 4, "float16": 2}

# --- 1.x entry record ------------------------------------------------------------------------------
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
DTYPE_CODES = {"float32": 1, "float16": 2, "int8": 3, "mixed": 4, "mixed8": 5}  # mixed, mixed8: format 2.0
DTYPE_NAMES = {v: k for k, v in DTYPE_CODES.items()}
V1_DTYPE_CODES = (1, 2, 3)  # a 1.x file may hold only these
DTYPE_SIZES = {"float32": 4, "float16": 2, "int8": 1, "mixed": 1, "mixed8": 1}  # bytes per weight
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
