"""Keeping the fine-tuning's small matrix products on one thread (torch and OpenBLAS)."""

from __future__ import annotations

import os
import threading


class SingleThreaded:
    """Run the fine-tuning's small matrix products on one thread (torch and OpenBLAS).

    The products are tiny (4096 x 32 x 32): threads gain nothing there, and on a small machine
    shared with other work, spinning BLAS threads make each step up to 10x slower. Best effort:
    OpenBLAS is found among the loaded libraries (Linux), other BLAS builds are left as they are.

    The thread counts are process-wide, and fits may run side by side in threads (the mainNet
    candidates, ``input_fit``): the first context to enter sets them to 1 and the last to leave
    restores them.
    """

    _blas = None
    _blas_looked = False
    _lock = threading.Lock()
    _depth = 0
    _saved = (None, None, False)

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
        cls = type(self)
        with cls._lock:
            torch_threads, blas_threads, torch_set = cls._saved
            if cls._depth == 0:
                blas = self._openblas()
                if blas is not None:
                    blas_threads = blas[0]()
                    blas[1](1)
            if self.use_torch and not torch_set:  # torch only once a torch fit asks for it
                import torch

                torch_threads, torch_set = torch.get_num_threads(), True
                torch.set_num_threads(1)
            cls._saved = (torch_threads, blas_threads, torch_set)
            cls._depth += 1
        return self

    def __exit__(self, *exc):
        cls = type(self)
        with cls._lock:
            cls._depth -= 1
            if cls._depth:
                return
            torch_threads, blas_threads, torch_set = cls._saved
            cls._saved = (None, None, False)
            if torch_set:
                import torch

                torch.set_num_threads(torch_threads)
            if blas_threads is not None:
                self._openblas()[1](blas_threads)


def torch_available() -> bool:
    if os.environ.get("BRDFZ_NO_TORCH"):
        return False
    try:
        import torch  # noqa: F401
    except ImportError:
        return False
    return True

