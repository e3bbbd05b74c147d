"""The method interface every representation in ``brdfz bench`` implements, and its registry.

A method turns a dense MERL table into a per-BRDF payload (``encode``) and back into a dense MERL
table (``decode``). The bench only ever compares decoded ``MerlTable`` objects, rendered with MERL's
floor lookup, so every method is measured by the same protocol (``benchmarks/PROTOCOL.md``).

Storage follows the paper's Eq. 13: ``Encoded.nbytes`` per BRDF, plus ``Method.shared_bytes``
(a model, a basis, a decoder) counted once for the whole corpus.

Adding a method (e.g. ``brdfz-latent``)::

    from brdfz.bench.methods import Encoded, Method, MethodUnavailable, register_method

    class Latent(Method):
        name = "brdfz-latent"
        description = "brdfz encoder -> 7 floats -> decoder"

        def __init__(self, ctx):
            model = find_my_model()            # whatever the model needs
            if model is None:                   # cannot run: skipped with a one-line note
                raise MethodUnavailable("no trained brdfz model found")
            self.model = model
            self.shared_bytes = model.decoder_nbytes

        def encode(self, table):                # MerlTable -> Encoded
            z = self.model.encode(table)
            return Encoded(payload=z, nbytes=z.astype("<f4").nbytes)

        def decode(self, enc):                  # Encoded -> MerlTable
            return self.model.decode_table(enc.payload)

    register_method("brdfz-latent", Latent)

and list the defining module in ``METHOD_MODULES`` below (``brdfz/bench/ours.py`` registers
``brdfz-latent`` and ``brdfz-mainnet`` this way). A factory may take no argument, the
:class:`BenchContext`, or the context and the concrete name (for parameterized families such as
``pca-k3``). Raising :class:`MethodUnavailable` from the factory (or from ``fit``) skips the method
with a note instead of failing the run.
"""

from __future__ import annotations

import importlib
import inspect
import re
from dataclasses import dataclass, field
from typing import Any, Callable

from ..brdf import MerlTable
from ..errors import BrdfzError

# Modules imported by load_methods(); each registers its methods at import time.
METHOD_MODULES = (
    "brdfz.bench.npf",
    "brdfz.bench.nbrdf_peer",
    "brdfz.bench.pca",
    "brdfz.bench.paper",
    "brdfz.bench.ours",
)


class MethodUnavailable(BrdfzError):
    """The method cannot run here (no model, no reference weights...): skipped with a note."""


@dataclass
class Encoded:
    """One BRDF's encoding: ``payload`` (bytes, array or any object) and its storage in bytes."""

    payload: Any
    nbytes: int
    meta: dict = field(default_factory=dict)


class Method:
    """Base class. Subclasses set ``name`` and implement ``encode`` and ``decode``."""

    name: str = "method"
    description: str = ""
    shared_bytes: int = 0  # model / basis / decoder, counted once for the corpus (Eq. 13)

    def fit(self, train_tables) -> None:
        """Learn shared data from an iterable of MerlTable (optional; default: nothing to learn)."""

    def prepare(self, table: MerlTable) -> None:
        """Called (untimed) before ``encode(table)``: load or fit the shared state it needs, warm caches.

        Encode/decode times then measure the per-BRDF work only; shared learning is a one-time cost.
        """

    def share(self) -> None:
        """Called once before the materials are split among worker processes (``bench -j``): build
        and persist the state that every material needs and that a worker would otherwise build
        again (a basis fitted on a fixed training set). Default: nothing; workers rebuild the rest
        from the same settings, with the same result."""

    def applies(self, table: MerlTable) -> bool:
        """Whether the method has anything to say about this material (a peer with released fits of
        some inputs only): when not, the material gets no row of it."""
        return True

    def encode(self, table: MerlTable) -> Encoded:
        raise NotImplementedError

    def decode(self, encoded: Encoded) -> MerlTable:
        raise NotImplementedError

    def notes(self) -> list[str]:
        """Lines worth printing with the results (what the method was fitted on, ...)."""
        return []


@dataclass
class BenchContext:
    """What factories may need: options, the reference model, logging."""

    pca_k: tuple = (1, 2, 3, 4, 5)
    reference_path: str | None = None
    materials: tuple = ()  # names of the materials being benched
    log: Callable[[str], None] = field(default=lambda msg: None)  # progress, stderr
    verbose: int = 0
    options: dict = field(default_factory=dict)
    _reference: Any = None
    _reference_error: str | None = None

    def reference_model(self):
        """The paper's released model, or raise MethodUnavailable when its weights are absent."""
        if self._reference is None and self._reference_error is None:
            from ..corpus.reference import ReferenceModel

            try:
                self._reference = ReferenceModel(self.reference_path)
            except BrdfzError as e:
                self._reference_error = str(e)
        if self._reference is None:
            raise MethodUnavailable(self._reference_error or "reference model unavailable")
        return self._reference


@dataclass
class MethodInfo:
    name: str
    factory: Callable
    description: str = ""
    default: bool = True  # part of "--methods all"
    pattern: str | None = None  # regex of concrete names of a parameterized family
    expand: Callable | None = None  # ctx -> concrete names of the family


METHODS: dict[str, MethodInfo] = {}


def register_method(name: str, factory: Callable, description: str = "", default: bool = True,
                    pattern: str | None = None, expand: Callable | None = None) -> None:
    """Register ``factory`` under ``name`` (a later registration of the same name replaces it).

    ``pattern``/``expand`` describe families: ``pca`` expands to ``pca-k1 .. pca-kN`` (from
    ``--pca-k``) and any name matching ``pca-k\\d+`` is built by the same factory.
    """
    if not description:
        description = (getattr(factory, "description", "") or (factory.__doc__ or "").strip().split("\n")[0])
    METHODS[name] = MethodInfo(name, factory, description, default, pattern, expand)


_load_errors: list[str] = []
_loaded = False


def load_methods() -> list[str]:
    """Import every module of METHOD_MODULES once; returns notes about modules that failed."""
    global _loaded
    if not _loaded:
        _loaded = True
        for mod in METHOD_MODULES:
            try:
                importlib.import_module(mod)
            except ImportError as e:
                _load_errors.append(f"methods of {mod} unavailable: {e}")
    return list(_load_errors)


def _call_factory(info: MethodInfo, ctx: BenchContext, concrete: str):
    f = info.factory
    try:
        n = len([p for p in inspect.signature(f).parameters.values()
                 if p.default is inspect.Parameter.empty
                 and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)])
    except (TypeError, ValueError):
        n = 1
    method = f() if n == 0 else (f(ctx) if n == 1 else f(ctx, concrete))
    if not getattr(method, "name", None) or method.name == "method":
        method.name = concrete
    return method


def expand_method_names(spec, ctx: BenchContext) -> list[str]:
    """``["all"]`` / ``["npf,pca"]`` / ``["pca-k3"]`` -> concrete, de-duplicated names (in order)."""
    load_methods()
    names: list[str] = []
    for item in spec or ["all"]:
        for tok in (t.strip() for t in str(item).split(",")):
            if not tok:
                continue
            if tok == "all":
                chosen = [n for n, i in METHODS.items() if i.default]
            else:
                chosen = [tok]
            for n in chosen:
                info = METHODS.get(n)
                if info is not None and info.expand is not None:
                    names.extend(info.expand(ctx))
                elif info is not None or _family_of(n) is not None:
                    names.append(n)
                else:
                    known = ", ".join(sorted(METHODS))
                    raise BrdfzError(f"unknown method {n!r} (known: {known}, all)")
    seen = set()
    return [n for n in names if not (n in seen or seen.add(n))]


def family_of(name: str) -> str:
    """The family a concrete method belongs to (``pca-k3`` -> ``pca``, ``brdfz-level-tiny`` ->
    ``brdfz-level``); a method of no family is its own."""
    load_methods()
    info = METHODS.get(name)
    if info is not None and info.expand is None:
        return name
    fam = _family_of(name)
    return fam.name if fam is not None else name


def _family_of(name: str) -> MethodInfo | None:
    for info in METHODS.values():
        if info.pattern and re.fullmatch(info.pattern, name):
            return info
    return None


def build_method(name: str, ctx: BenchContext):
    """A ready Method, or raise MethodUnavailable (skip with a note)."""
    load_methods()
    info = METHODS.get(name)
    if info is None or info.expand is not None:
        info = _family_of(name) or info
    if info is None:
        raise BrdfzError(f"unknown method {name!r}")
    return _call_factory(info, ctx, name)
