"""Keeping the fine-tuning's small matrix products on one thread (torch and OpenBLAS)."""

from __future__ import annotations

import os


class SingleThreaded:
    """Run the fine-tuning's small matrix products on one thread (torch and OpenBLAS).

    The products are tiny (4096 x 32 x 32): threads gain nothing there, and on a small machine
    shared with other work, spinning BLAS threads make each step up to 10x slower. Best effort:
    OpenBLAS is found among the loaded libraries (Linux), other BLAS builds are left as they are.
    """

    _blas = None
    _blas_looked = False

    def __init__(self, use_torch: bool):
        self.use_torch = use_torch

    @classmethod
    def _openblas(cls):
        if not cls._blas_looked:
            cls._blas_looked = True
            try:
                import ctypes
                import re

                with open("/proc/self/maps") as f:
                    paths = sorted(set(re.findall(r"(/\S*openblas\S*\.so\S*)", f.read())))
                for p in paths:
                    lib = ctypes.CDLL(p)
                    for prefix in ("scipy_openblas", "openblas"):
                        for suffix in ("64_", ""):
                            get = getattr(lib, f"{prefix}_get_num_threads{suffix}", None)
                            put = getattr(lib, f"{prefix}_set_num_threads{suffix}", None)
                            if get is not None and put is not None:
                                get.restype = ctypes.c_int
                                put.argtypes = [ctypes.c_int]
                                cls._blas = (get, put)
                                return cls._blas
            except Exception:  # noqa: BLE001 - best effort only
                cls._blas = None
        return cls._blas

    def __enter__(self):
        self._torch_threads = self._blas_threads = None
        if self.use_torch:
            import torch

            self._torch_threads = torch.get_num_threads()
            torch.set_num_threads(1)
        blas = self._openblas()
        if blas is not None:
            self._blas_threads = blas[0]()
            blas[1](1)
        return self

    def __exit__(self, *exc):
        if self._torch_threads is not None:
            import torch

            torch.set_num_threads(self._torch_threads)
        if self._blas_threads is not None:
            self._openblas()[1](self._blas_threads)


def torch_available() -> bool:
    if os.environ.get("BRDFZ_NO_TORCH"):
        return False
    try:
        import torch  # noqa: F401
    except ImportError:
        return False
    return True

