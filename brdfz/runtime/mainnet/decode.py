"""Decoding a mainNet through ONNX Runtime: the tiny weights-as-inputs graphs shipped in
``brdfz/models/mainnet_graphs`` (no ``onnx`` package needed), on features or on the whole MERL
grid (:func:`decode_mainnet_table`, equal to ``brdfz.mainnet.mainnet_eval`` to float32 rounding)."""

from __future__ import annotations

import os
import threading

import numpy as np

from ...brdf import MERL_SCALE, MERL_SHAPE, MISSING_STORED, MerlTable, merl_geometric_mask
from ...errors import ModelError
from ...mainnet import DECODE_CHUNK, Y_SCALE

# Rows per ONNX Runtime call in a table decode: small enough that a 32-wide layer's activations
# (4,096 x 32 floats = 512 KiB) stay in a core's L2 cache; about 20% faster than 16k-32k-row
# chunks on the dev machine.
TABLE_CHUNK = 1 << 12
_LOCK = threading.Lock()
_GRAPH_SESSIONS: dict = {}


def mainnet_graph_path(n_layers: int) -> str:
    from ...models.mainnet_graphs import graph_path

    return graph_path(n_layers)


def _graph_session(n_layers: int, threads: int | None = None):
    key = (n_layers, threads)
    with _LOCK:
        sess = _GRAPH_SESSIONS.get(key)
        if sess is None:
            path = mainnet_graph_path(n_layers)
            if not os.path.isfile(path):
                raise ModelError(f"no mainNet graph for {n_layers} layers (brdfz/models/mainnet_graphs)", path)
            from ..session import make_session

            with open(path, "rb") as f:
                sess = make_session(f.read(), threads)
            _GRAPH_SESSIONS[key] = sess
    return sess


def mainnet_eval_onnx(layers, x, threads: int | None = None, chunk: int = DECODE_CHUNK) -> np.ndarray:
    """The mainNet through ONNX Runtime: (N, 4) features -> mapped y (N, 3) float32."""
    layers = [(np.ascontiguousarray(W, np.float32), np.ascontiguousarray(b, np.float32)) for W, b in layers]
    sess = _graph_session(len(layers), threads)
    feed = {}
    for i, (W, b) in enumerate(layers):
        feed[f"W{i}"] = W
        feed[f"b{i}"] = b
    x = np.ascontiguousarray(x, np.float32)
    out = np.empty((x.shape[0], layers[-1][0].shape[1]), np.float32)
    for s in range(0, x.shape[0], chunk):
        feed["x"] = x[s:s + chunk]
        out[s:s + chunk] = sess.run(["y"], feed)[0]
    return out


_FLAT_INDEX: tuple | None = None


def _flat_indices():
    """Flat (1,458,000) indices of the bins above / below the horizon (cached)."""
    global _FLAT_INDEX
    if _FLAT_INDEX is None:
        m = merl_geometric_mask().ravel()
        _FLAT_INDEX = (np.flatnonzero(m), np.flatnonzero(~m))
        for a in _FLAT_INDEX:
            a.setflags(write=False)
    return _FLAT_INDEX


_INV_SCALE32 = (1.0 / np.asarray(MERL_SCALE, np.float64)).astype(np.float32)


def _stored_from_mapped32(y: np.ndarray) -> np.ndarray:
    """Mapped y (n, 3) float32 -> MERL stored values (n, 3): f = expm1^4(0.15 max(y, 0)),
    stored = f / MERL_SCALE, a row with a non-finite value -> missing. The mapping runs in float32
    as the spec's reference evaluation does (section 10): 5x faster than the float64 of
    ``runtime.table.table_from_mapped``, within 5e-6 relative of it up to
    f_r = 1e3 /sr and 1.1e-5 up to 2.7e5 /sr (y = 5.5); above y ~ 6.63 float32 overflows and
    the row becomes missing."""
    v = np.maximum(y, 0)
    v *= np.float32(Y_SCALE)
    with np.errstate(over="ignore"):
        for _ in range(4):
            np.expm1(v, out=v)
        v *= _INV_SCALE32
    if not np.isfinite(v.sum()):  # one cheap pass: overflow is rare (a NaN/inf sum is exact)
        v[~np.isfinite(v).all(axis=1)] = MISSING_STORED
    return v


def decode_mainnet_table(layers, name: str = "", threads: int | None = None) -> MerlTable:
    """A mainNet (layers, or an entry with ``.layers``) -> the dense MERL table at the bin centres
    above the horizon (below-horizon entries missing), through ONNX Runtime.

    With two or more threads (default: the cores available) the work is a two-stage pipeline:
    one thread runs the single-threaded mainNet graph chunk after chunk, the other maps each
    finished chunk to MERL units (float32, as the spec's reference) and scatters it into the
    table. ONNX Runtime and numpy release the GIL. On the 2-vCPU dev machine this beat splitting
    the chunks between two symmetric workers (0.093 vs 0.101 s, best of 7): two matrix-product
    streams contend for the same floating-point units, a product and a transcendental stream
    less. The result does not depend on the thread count.
    """
    import queue
    import threading

    from ..grid import merl_grid_features
    from ..session import default_threads

    layers = layers.layers if hasattr(layers, "layers") else layers
    layers = [(np.ascontiguousarray(W, np.float32), np.ascontiguousarray(b, np.float32)) for W, b in layers]
    sess = _graph_session(len(layers), 1)
    feed = {}
    for i, (W, b) in enumerate(layers):
        feed[f"W{i}"] = W
        feed[f"b{i}"] = b
    x = merl_grid_features()
    valid, below = _flat_indices()
    stored = np.empty((int(np.prod(MERL_SHAPE)), 3))
    n = x.shape[0]

    def finish(s: int, y: np.ndarray) -> None:
        stored[valid[s:s + TABLE_CHUNK]] = _stored_from_mapped32(y)

    if max(1, threads or default_threads()) == 1:
        stored[below] = MISSING_STORED
        for s in range(0, n, TABLE_CHUNK):
            feed["x"] = x[s:s + TABLE_CHUNK]
            finish(s, sess.run(["y"], feed)[0])
    else:
        done: queue.Queue = queue.Queue(maxsize=64)
        failure: list = []

        def consume() -> None:
            stored[below] = MISSING_STORED
            while (item := done.get()) is not None:
                if not failure:
                    try:
                        finish(*item)
                    except BaseException as e:  # re-raised in the caller's thread
                        failure.append(e)

        worker = threading.Thread(target=consume, name="brdfz-mainnet-unmap", daemon=True)
        worker.start()
        try:
            for s in range(0, n, TABLE_CHUNK):
                if failure:
                    break
                feed["x"] = x[s:s + TABLE_CHUNK]
                done.put((s, sess.run(["y"], feed)[0]))
        finally:
            done.put(None)
            worker.join()
        if failure:
            raise failure[0]
    return MerlTable(stored.reshape(MERL_SHAPE + (3,)), name=name)
