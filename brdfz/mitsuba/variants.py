"""Choosing a Mitsuba variant: the vectorised ``llvm_ad_rgb`` when a usable LLVM is there, else scalar.

Mitsuba 3.9.1 from the package index renders in ``scalar_rgb`` as is. ``llvm_ad_rgb`` JIT-compiles
through the system's libLLVM, and LLVM 14/15 (Debian 12's default) cannot compile its kernels
("Cannot select ... fminimum"); Debian's ``libllvm19`` works. Before Dr.Jit starts we point
``DRJIT_LIBLLVM_PATH`` at the newest libLLVM >= 16 we find (unless the variable is set already),
and after it starts we check the version it loaded, so a missing or old LLVM gives one clear
message and the scalar fallback instead of a failed kernel compilation.
"""

from __future__ import annotations

import glob
import os
import re

from ..errors import BrdfzError

MIN_LLVM = 16
LLVM_HINT = ("install LLVM >= 16 (Debian: apt-get install libllvm19) and, if it is not found, set "
             "DRJIT_LIBLLVM_PATH to its libLLVM.so.19.1 (dpkg -L libllvm19)")
_SEARCH = ("/usr/lib/x86_64-linux-gnu/libLLVM*.so*", "/usr/lib/aarch64-linux-gnu/libLLVM*.so*",
           "/usr/lib/llvm-*/lib/libLLVM*.so*", "/usr/lib64/libLLVM*.so*", "/usr/local/lib/libLLVM*.so*")


class MitsubaUnavailable(BrdfzError):
    """Mitsuba 3 is not installed, or the requested variant cannot run here."""


def _version_of(path: str) -> int:
    m = re.search(r"libLLVM[-.]?(?:so\.)?(\d+)", os.path.basename(path))
    return int(m.group(1)) if m else 0


def find_libllvm() -> str | None:
    """The newest libLLVM >= 16 on the usual library paths, or None."""
    best, best_v = None, 0
    for pattern in _SEARCH:
        for p in glob.glob(pattern):
            v = _version_of(p)
            if v >= MIN_LLVM and v > best_v and os.path.isfile(p):
                best, best_v = p, v
    return best


def prepare_environment() -> None:
    """Set DRJIT_LIBLLVM_PATH before Dr.Jit loads (no effect once it has: call early)."""
    if not os.environ.get("DRJIT_LIBLLVM_PATH"):
        path = find_libllvm()
        if path:
            os.environ["DRJIT_LIBLLVM_PATH"] = path


def import_mitsuba():
    prepare_environment()
    try:
        import mitsuba as mi
    except ImportError:
        raise MitsubaUnavailable("Mitsuba 3 is not installed (pip install 'brdfz[render]')") from None
    return mi


def llvm_problem() -> str | None:
    """Why llvm variants cannot run here (None: they can)."""
    import_mitsuba()
    import drjit as dr

    if not dr.has_backend(dr.JitBackend.LLVM):
        return f"Dr.Jit found no libLLVM; {LLVM_HINT}"
    version = tuple(dr.detail.llvm_version())
    if version[0] < MIN_LLVM:
        return (f"Dr.Jit loaded LLVM {'.'.join(map(str, version))}, which cannot compile Mitsuba's "
                f"kernels; {LLVM_HINT}")
    return None


def cuda_available() -> bool:
    import_mitsuba()
    import drjit as dr

    return bool(dr.has_backend(dr.JitBackend.CUDA))


def choose_variant(requested: str | None = None, log=None) -> str:
    """Set and return a Mitsuba variant: ``requested``, or 'auto' = cuda_ad_rgb (with a GPU),
    llvm_ad_rgb (with LLVM >= 16), scalar_rgb. An llvm request without a usable LLVM falls back to
    scalar_rgb with a message on ``log``."""
    mi = import_mitsuba()
    log = log or (lambda msg: None)
    requested = requested or "auto"
    if requested == "auto":
        if cuda_available():
            variant = "cuda_ad_rgb"
        else:
            problem = llvm_problem()
            variant = "llvm_ad_rgb" if problem is None else "scalar_rgb"
            if problem:
                log(f"note: rendering in scalar_rgb (slow): {problem}")
    else:
        variant = requested
        if variant not in mi.variants():
            raise MitsubaUnavailable(f"unknown Mitsuba variant {variant!r} (available: {', '.join(mi.variants())})")
        if variant.startswith("llvm_"):
            problem = llvm_problem()
            if problem:
                log(f"note: {variant} unavailable, falling back to scalar_rgb: {problem}")
                variant = "scalar_rgb"
        elif variant.startswith("cuda_") and not cuda_available():
            raise MitsubaUnavailable(f"{variant} needs a CUDA GPU, and Dr.Jit found none")
    if variant != "scalar_rgb" and not variant.endswith("_rgb"):
        raise MitsubaUnavailable(f"variant {variant!r}: brdfz materials are RGB; use an *_rgb variant")
    mi.set_variant(variant)
    return variant
