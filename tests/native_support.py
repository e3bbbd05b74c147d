"""Building brdfz/native once per test session, and a ctypes view of libbrdfz.so for the tests.

The build goes to a temporary folder (``make BUILD=...``), never into the source tree. Tests skip
with the reason when there is no C compiler or no ``zstd.h``.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import struct
import subprocess
import zlib

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NATIVE = os.path.join(REPO, "brdfz", "native")
VECTORS = os.path.join(REPO, "spec", "vectors")
SANITIZE = "-O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer"


def compiler() -> str:
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        pytest.skip(f"no C compiler ({cc!r} not found): the native library cannot be built")
    return cc


def need_zstd_header(cc: str, tmp: str) -> None:
    probe = os.path.join(tmp, "probe.c")
    with open(probe, "w") as f:
        f.write("#include <zstd.h>\nint main(void) { return ZSTD_versionNumber() < 10400; }\n")
    r = subprocess.run([cc, probe, "-o", os.path.join(tmp, "probe"), "-lzstd"], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip("no zstd.h / libzstd to link (install libzstd-dev): the native library cannot be built")


def make(build: str, *targets: str, **variables: str) -> subprocess.CompletedProcess:
    cmd = ["make", "-s", "-C", NATIVE, f"BUILD={build}", *(f"{k}={v}" for k, v in variables.items()), *targets]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed:\n{r.stdout}\n{r.stderr}")
    return r


class Build:
    """The products of one build: brdfzc, libbrdfz.a, libbrdfz.so, their folder."""

    def __init__(self, folder: str):
        self.folder = folder
        self.brdfzc = os.path.join(folder, "brdfzc")
        self.static = os.path.join(folder, "libbrdfz.a")
        self.shared = os.path.join(folder, "libbrdfz.so")
        self._lib = None

    @property
    def lib(self) -> "Lib":
        if self._lib is None:
            self._lib = Lib(self.shared)
        return self._lib


_BUILT: dict = {}


def build_native(tmp_path_factory) -> Build:
    """The library built once per session (every test module that needs it shares the build)."""
    if "build" not in _BUILT:
        cc = compiler()
        root = str(tmp_path_factory.mktemp("native"))
        need_zstd_header(cc, root)
        folder = os.path.join(root, "build")
        make(folder, "all", "shared", CC=cc)
        _BUILT["build"] = Build(folder)
    return _BUILT["build"]


# ------------------------------------------------------------------------------------ ctypes


class Error(ctypes.Structure):
    _fields_ = [("code", ctypes.c_int), ("entry", ctypes.c_int32), ("offset", ctypes.c_int64),
                ("message", ctypes.c_char * 320)]


class NativeError(Exception):
    def __init__(self, category: str, message: str):
        super().__init__(f"{category}: {message}")
        self.category = category
        self.message = message


_F32P = np.ctypeslib.ndpointer(np.float32, flags="C_CONTIGUOUS")
_F64P = np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS")
_U32P = np.ctypeslib.ndpointer(np.uint32, flags="C_CONTIGUOUS")


class Lib:
    """The handful of libbrdfz calls the tests need, with numpy arrays."""

    def __init__(self, path: str):
        lib = ctypes.CDLL(path)
        vp, sz, ep = ctypes.c_void_p, ctypes.c_size_t, ctypes.POINTER(Error)
        lib.brdfz_open_memory.argtypes = [ctypes.c_char_p, sz, vp, ctypes.POINTER(vp), ep]
        lib.brdfz_close.argtypes = [vp]
        lib.brdfz_result_name.restype = ctypes.c_char_p
        lib.brdfz_result_name.argtypes = [ctypes.c_int]
        lib.brdfz_get_mainnet.argtypes = [vp, sz, ctypes.POINTER(vp), ep]
        lib.brdfz_mainnet_eval.argtypes = [vp, _F32P, _F32P, sz, _F32P, ep]
        lib.brdfz_mainnet_eval_angles.argtypes = [vp, _F64P, sz, _F32P, ep]
        lib.brdfz_mainnet_eval_bins.argtypes = [vp, _U32P, sz, _F32P, ep]
        lib.brdfz_mainnet_merl_table.argtypes = [vp, _F32P, ep]
        lib.brdfz_get_residual.argtypes = [vp, sz, ctypes.POINTER(vp), ep]
        lib.brdfz_residual_eval.argtypes = [vp, _F32P, _F32P, sz, _F32P, ep]
        lib.brdfz_residual_eval_angles.argtypes = [vp, _F64P, sz, _F32P, ep]
        lib.brdfz_mainnet_is_residual.argtypes = [vp]
        lib.brdfz_entry_count.restype = sz
        lib.brdfz_entry_count.argtypes = [vp]
        self.c = lib

    def _check(self, rc: int, err: Error) -> None:
        if rc != 0:
            raise NativeError(self.c.brdfz_result_name(rc).decode(), err.message.decode("utf-8", "replace"))

    def open(self, data: bytes) -> "Archive":
        handle, err = ctypes.c_void_p(), Error()
        rc = self.c.brdfz_open_memory(data, len(data), None, ctypes.byref(handle), ctypes.byref(err))
        self._check(rc, err)
        return Archive(self, handle)


class Archive:
    def __init__(self, lib: Lib, handle):
        self.lib, self.handle = lib, handle

    def close(self) -> None:
        if self.handle:
            self.lib.c.brdfz_close(self.handle)
            self.handle = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __len__(self) -> int:
        return self.lib.c.brdfz_entry_count(self.handle)

    def _net(self, index: int):
        net, err = ctypes.c_void_p(), Error()
        self.lib._check(self.lib.c.brdfz_get_mainnet(self.handle, index, ctypes.byref(net), ctypes.byref(err)), err)
        return net

    def residual(self, index: int):
        """The residual network of latent entry ``index`` (a brdfz_mainnet pointer)."""
        net, err = ctypes.c_void_p(), Error()
        self.lib._check(self.lib.c.brdfz_get_residual(self.handle, index, ctypes.byref(net), ctypes.byref(err)), err)
        return net

    def eval(self, index: int, wi: np.ndarray, wo: np.ndarray, net=None) -> np.ndarray:
        wi, wo = (np.ascontiguousarray(a, np.float32).reshape(-1, 3) for a in (wi, wo))
        out, err = np.empty((wi.shape[0], 3), np.float32), Error()
        net = self._net(index) if net is None else net
        self.lib._check(self.lib.c.brdfz_mainnet_eval(net, wi, wo, wi.shape[0], out, ctypes.byref(err)), err)
        return out

    def eval_angles(self, index: int, angles: np.ndarray, net=None) -> np.ndarray:
        a = np.ascontiguousarray(angles, np.float64).reshape(-1, 3)
        out, err = np.empty((a.shape[0], 3), np.float32), Error()
        net = self._net(index) if net is None else net
        self.lib._check(self.lib.c.brdfz_mainnet_eval_angles(net, a, a.shape[0], out, ctypes.byref(err)), err)
        return out

    def residual_eval(self, net, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        """r at direction pairs; ``net`` from :meth:`residual` (or any brdfz_mainnet pointer)."""
        wi, wo = (np.ascontiguousarray(a, np.float32).reshape(-1, 3) for a in (wi, wo))
        out, err = np.empty((wi.shape[0], 3), np.float32), Error()
        self.lib._check(self.lib.c.brdfz_residual_eval(net, wi, wo, wi.shape[0], out, ctypes.byref(err)), err)
        return out

    def residual_eval_angles(self, net, angles: np.ndarray) -> np.ndarray:
        a = np.ascontiguousarray(angles, np.float64).reshape(-1, 3)
        out, err = np.empty((a.shape[0], 3), np.float32), Error()
        self.lib._check(self.lib.c.brdfz_residual_eval_angles(net, a, a.shape[0], out, ctypes.byref(err)), err)
        return out

    def eval_bins(self, index: int, bins: np.ndarray) -> np.ndarray:
        b = np.ascontiguousarray(bins, np.uint32)
        out, err = np.empty((b.size, 3), np.float32), Error()
        self.lib._check(self.lib.c.brdfz_mainnet_eval_bins(self._net(index), b, b.size, out, ctypes.byref(err)), err)
        return out

    def merl_table(self, index: int) -> np.ndarray:
        out, err = np.empty((90 * 90 * 180, 3), np.float32), Error()
        self.lib._check(self.lib.c.brdfz_mainnet_merl_table(self._net(index), out, ctypes.byref(err)), err)
        return out


# ------------------------------------------------------------------------------------ 2.0 files


def python_verdict(data: bytes) -> tuple[str, str]:
    """(category, message) of brdfz's Python reader on ``data``; ("ok", "") if it reads."""
    from brdfz.archive import Archive, ArchiveError

    names = {
        "BadMagicError": "bad_magic", "TruncatedError": "truncated", "UnsupportedVersionError": "unsupported_version",
        "ChecksumError": "checksum", "ReservedBitError": "reserved_bit", "LimitError": "limit",
        "UnknownKindError": "unknown_kind", "InvalidFieldError": "invalid_field", "TrailingDataError": "trailing_data",
        "CompressionError": "compression", "MetadataError": "metadata", "ModelHashError": "model_hash",
    }
    try:
        Archive.from_bytes(data)
    except ArchiveError as e:
        return names[type(e).__name__], str(e)
    return "ok", ""


def _varint(data: bytes, pos: int) -> tuple[int, int]:
    value = 0
    for i in range(4):
        value |= (data[pos + i] & 0x7F) << (7 * i)
        if not data[pos + i] & 0x80:
            return value, pos + i + 1
    raise ValueError("bad varint")


def _encode_varint(value: int) -> bytes:
    out = bytearray()
    while True:
        out.append((value & 0x7F) | (0x80 if value > 0x7F else 0))
        value >>= 7
        if not value:
            return bytes(out)


def v2_records(data: bytes) -> tuple[bytes, list[dict]]:
    """A valid 2.0 file as (its header, check included; its entry records as dicts of kind, flags,
    name, meta, body)."""
    count, p = _varint(data, 11)
    models, p = _varint(data, p)
    mlen, p = _varint(data, p)
    for _ in range(models):
        p += 17 + data[p + 16]
    pos = p + mlen + 4
    header, records = data[:pos], []
    for _ in range(count):
        kind, flags = data[pos], data[pos + 1]
        nlen, q = _varint(data, pos + 2)
        clen, q = _varint(data, q)
        blen, q = _varint(data, q)
        records.append({"kind": kind, "flags": flags, "name": data[q:q + nlen], "meta": data[q + nlen:q + nlen + clen],
                        "body": data[q + nlen + clen:q + nlen + clen + blen]})
        pos = q + nlen + clen + blen + 4
    assert pos == len(data)
    return header, records


def v2_file(header: bytes, records: list[dict]) -> bytes:
    """The bytes of a 2.0 file from :func:`v2_records`'s parts, every check value recomputed (the
    header's fields, the entry count included, are as given)."""
    crc = zlib.crc32(header[:-4])
    out = bytearray(header[:-4] + struct.pack("<I", crc))
    for r in records:
        rec = (bytes([r["kind"], r["flags"]]) + _encode_varint(len(r["name"])) + _encode_varint(len(r["meta"]))
               + _encode_varint(len(r["body"])) + r["name"] + r["meta"] + r["body"])
        crc = zlib.crc32(rec, crc)
        out += rec + struct.pack("<I", crc)
    return bytes(out)
