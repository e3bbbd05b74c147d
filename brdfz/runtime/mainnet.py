"""Standalone per-BRDF mainNets: hyperNet initialization, fine-tuning, quantization, decoding.

A mainNet (spec/FORMAT.md, "mainnet entries") is a plain MLP on the angle features x of
``brdfz.features`` to the mapped value y: layers ``h = relu(h @ W + b)`` with W of shape (in, out),
ReLU after every layer including the last; f_r = ``unmap_values(y)``. The default widths are the
paper's 4 -> 16 -> 32 -> 32 -> 16 -> 3 (2,259 parameters).

Encoding (``brdfz encode --mode mainnet``, :func:`mainnet_from_latent`):

1. the model folder's ``hypernet.onnx`` maps the material's latent z to all mainNet parameters
   (flat, in storage order W1, b1, W2, b2, ... with every W row-major (in, out));
2. those weights are fine-tuned on the input's own observations: Adam on a fixed random subset
   (``FINETUNE_POINTS``), mini-batches of ``BATCH`` drawn from it, cosine-decayed learning rate.
   The loss is the plain mean squared error in the mapped domain (the NP's own training loss).
   Weightings toward what a rendering sees were tried on analytic materials (w = cos_i cos_o,
   see :func:`brdfz.features.render_weight`, and w growing with the mapped value to favour
   highlights): both gave lower rendering PSNR than the unweighted loss at 300 steps (-2.5 and
   -1 dB on average), so they are not the default (``finetune_layers(weights=...)`` accepts any).
   The start is the hyperNet output unless a generic random mainNet already fits better.
   The last ``QAT_FRACTION`` of the steps are quantization-aware (straight-through): the
   forward pass uses the weights rounded to the storage dtype, the update goes to float32
   weights, so the stored (float16 / int8) network is the one that was fitted;
3. the result is rounded to the storage dtype exactly as the archive writer stores it, and the
   mapped-domain RMSE (unweighted, on an independent random subset of the observations) of the
   hyperNet output and of the stored network are reported.

The fine-tuning runs in torch when it can be imported (fast path) and otherwise in numpy (a
vectorized forward/backward of the MLP, Adam as torch implements it). Both follow the same
algorithm and the same mini-batch sequence, single-threaded (the products are tiny); each is
deterministic for a given seed (the same bytes are stored on every run with the same backend),
and the two agree to float32 rounding, not bit for bit. Measured on the 2-core dev machine,
300 steps take about 2 s in numpy and 1.5 s in torch (plus about 2 s to import torch once);
BRDFZ_NO_TORCH=1 forces numpy.

Decoding (:func:`decode_mainnet_table`) evaluates the network through ONNX Runtime with the tiny
weights-as-inputs graphs shipped in ``brdfz/models/mainnet_graphs`` (no ``onnx`` package needed)
at the MERL bin centres, and equals :func:`mainnet_eval_numpy` to float32 rounding.
"""

from __future__ import annotations

import math
import os
import threading

import numpy as np

from ..brdf import MERL_SCALE, MERL_SHAPE, MISSING_STORED, MerlTable, merl_geometric_mask
from ..errors import BrdfzError, ModelError
from ..features import Y_SCALE

DEFAULT_WIDTHS = (4, 16, 32, 32, 16, 3)
FINETUNE_POINTS = 32768  # observations fine-tuned on (fixed random subset)
EVAL_POINTS = 65536  # observations the reported errors are measured on (another subset)
BATCH = 4096  # mini-batch per Adam step, drawn from the fine-tuning subset
LR = 1e-2  # peak Adam learning rate (cosine decay to LR * MIN_LR_RATIO)
MIN_LR_RATIO = 0.05
WARMUP = 10  # steps of linear warm-up: keeps the first Adam steps from wrecking a good init
QAT_FRACTION = 0.25  # last fraction of steps trained through the storage rounding
# Decoder pseudo-observations added to inputs with fewer than FINETUNE_POINTS observations, as a
# prior where there are none. Off: with 0.5 % and 2 % of an analytic table's bins (5k-20k points)
# the mainNet did not overfit, and the prior cost 3-13 dB of rendering PSNR with the dev decoder.
PRIOR_POINTS = 0
PRIOR_WEIGHT = 0.1  # loss weight of one pseudo-observation relative to one observation
INTERPOLANT_POINTS = 32768  # points of a source's own interpolation added to the fine-tuning set
FALLBACK_PRIOR_POINTS = 16384  # prior points when the plain fit extrapolates wildly (see below)
EXTRAPOLATION_MARGIN = 1.0  # mapped units above the largest observed value (~100x in f_r near 1e3)
DECODE_CHUNK = 1 << 15
# Rows per ONNX Runtime call in a table decode: small enough that a 32-wide layer's activations
# (4,096 x 32 floats = 512 KiB) stay in a core's L2 cache; about 20% faster than 16k-32k-row
# chunks on the dev machine.
TABLE_CHUNK = 1 << 12
ADAM_BETAS = (0.9, 0.999)
ADAM_EPS = 1e-8
DTYPES = ("float32", "float16", "int8")


# --------------------------------------------------------------------------------------- layout


def layer_shapes(widths) -> list[tuple[tuple[int, int], tuple[int]]]:
    return [((int(a), int(b)), (int(b),)) for a, b in zip(widths[:-1], widths[1:])]


def param_count(widths) -> int:
    return sum(a * b + b for (a, b), _ in layer_shapes(widths))


def widths_of(layers) -> tuple[int, ...]:
    return (int(np.shape(layers[0][0])[0]),) + tuple(int(np.shape(W)[1]) for W, _ in layers)


def flatten_layers(layers) -> np.ndarray:
    """Layers -> flat float32 vector in storage order: W1 (row-major), b1, W2, b2, ..."""
    return np.concatenate([np.asarray(t, np.float32).ravel() for W, b in layers for t in (W, b)])


def unflatten_params(params, widths=DEFAULT_WIDTHS) -> list[tuple[np.ndarray, np.ndarray]]:
    """Flat parameter vector (P,) (or (1, P)) -> [(W (in, out), b (out,)), ...] float32 copies."""
    p = np.asarray(params, np.float32).reshape(-1)
    if p.size != param_count(widths):
        raise ModelError(f"{p.size} mainNet parameters do not fit widths {list(widths)} "
                         f"({param_count(widths)} needed)")
    out, pos = [], 0
    for (a, b), _ in layer_shapes(widths):
        W = p[pos:pos + a * b].reshape(a, b).copy()
        pos += a * b
        out.append((W, p[pos:pos + b].copy()))
        pos += b
    return out


def init_layers(widths=DEFAULT_WIDTHS, seed: int = 0, y_mean=None) -> list[tuple[np.ndarray, np.ndarray]]:
    """A random starting mainNet (He-normal weights, zero hidden biases). The last layer starts
    small with its bias at ``y_mean`` (per channel) so that no output starts dead under the ReLU."""
    rng = np.random.default_rng([seed, 4242])
    layers = []
    n = len(widths) - 1
    for i, ((a, b), _) in enumerate(layer_shapes(widths)):
        std = math.sqrt(2.0 / a) * (0.1 if i == n - 1 else 1.0)
        W = rng.normal(0.0, std, (a, b)).astype(np.float32)
        bias = np.full(b, 0.01, np.float32)
        if i == n - 1:
            bias = np.full(b, 0.5, np.float32) if y_mean is None else np.asarray(y_mean, np.float32).copy()
        layers.append((W, bias))
    return layers


# ----------------------------------------------------------------------------------- evaluation


def mainnet_eval_numpy(layers, x, chunk: int = DECODE_CHUNK) -> np.ndarray:
    """Reference evaluation in the layers' dtype (float32 normally): (N, 4) -> mapped y (N, 3)."""
    dt = np.result_type(*(np.asarray(W).dtype for W, _ in layers))
    x = np.asarray(x, dt).reshape(-1, np.shape(layers[0][0])[0])
    out = np.empty((x.shape[0], np.shape(layers[-1][0])[1]), dt)
    for s in range(0, x.shape[0], chunk):
        h = x[s:s + chunk]
        for W, b in layers:
            h = h @ np.asarray(W, dt)
            h += np.asarray(b, dt)
            np.maximum(h, 0, out=h)
        out[s:s + chunk] = h
    return out


def uniform_angles(rng: np.random.Generator, n: int):
    """n (theta_h, theta_d, phi_d) uniform in (sqrt-warped theta_h, theta_d, phi_d), as the MERL
    grid's bins are, restricted to above the horizon."""
    from ..geometry import cos_terms

    out, have = [], 0
    while have < n:
        u = rng.random((2 * (n - have) + 16, 3))
        th, td, pd = u[:, 0] ** 2 * (np.pi / 2), u[:, 1] * (np.pi / 2), u[:, 2] * np.pi
        ci, co = cos_terms(th, td, pd)
        ok = (ci > 0) & (co > 0)
        out.append(np.stack([th[ok], td[ok], pd[ok]]))
        have += out[-1].shape[1]
    a = np.concatenate(out, axis=1)[:, :n]
    return a[0], a[1], a[2]


def uniform_features(rng: np.random.Generator, n: int) -> np.ndarray:
    """Features at :func:`uniform_angles`."""
    from ..features import angle_features

    return angle_features(*uniform_angles(rng, n))


def interpolant_points(fn, n: int, seed: int = 0):
    """(x, y): a source's own continuous BRDF ``fn`` at n uniform random angles, mapped.

    Non-finite values (none expected) are dropped."""
    from ..features import angle_features, map_values

    th, td, pd = uniform_angles(np.random.default_rng([seed, 4]), n)
    f = np.asarray(fn(th, td, pd), np.float64).reshape(-1, 3)
    ok = np.all(np.isfinite(f), axis=1)
    return angle_features(th[ok], td[ok], pd[ok]), map_values(f[ok])


# --------------------------------------------------------------------------------- quantization


def quantize_layers(layers, dtype: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """The float32 values the archive stores for ``layers`` in ``dtype`` (float16 rounding or
    per-tensor int8 with the archive's canonical scale)."""
    if dtype not in DTYPES:
        raise BrdfzError(f"unknown mainnet dtype {dtype!r} (one of {', '.join(DTYPES)})")
    layers = [(np.asarray(W, np.float32), np.asarray(b, np.float32)) for W, b in layers]
    if dtype == "float32":
        return [(W.copy(), b.copy()) for W, b in layers]
    try:
        from ..archive.mainnet import decode_weights, encode_weights
    except ImportError:  # pragma: no cover - archive package missing
        return [tuple(_quantize_tensor(t, dtype) for t in layer) for layer in layers]
    try:
        return decode_weights(encode_weights(layers, dtype), widths_of(layers), dtype)
    except ValueError as e:
        raise BrdfzError(f"cannot store the mainNet as {dtype}: {e}") from None


def _quantize_tensor(t: np.ndarray, dtype: str) -> np.ndarray:
    """Fast per-tensor rounding used inside quantization-aware steps (numpy path)."""
    if dtype == "float32":
        return t
    if dtype == "float16":
        with np.errstate(over="ignore"):
            return np.clip(t, -65504, 65504).astype(np.float16).astype(np.float32)
    m = float(np.max(np.abs(t))) if t.size else 0.0
    if m < 2.0 ** -100:
        return np.zeros_like(t)
    s = np.float32(m / 127.0)
    return (np.clip(np.rint(t / s), -127, 127) * s).astype(np.float32)


# ------------------------------------------------------------------------ numpy forward/backward


def loss_and_grads(layers, x, y, w=None):
    """Weighted MSE L = sum_i w_i ||mlp(x_i) - y_i||^2 / (C sum_i w_i) and dL/d(W, b) per layer.

    Computed in the layers' dtype (float64 inputs give float64 gradients: the gradient check).
    """
    dt = np.result_type(*(np.asarray(W).dtype for W, _ in layers))
    x = np.asarray(x, dt)
    y = np.asarray(y, dt)
    n, c = y.shape
    w = np.ones(n, dt) if w is None else np.asarray(w, dt)
    acts = [x]
    h = x
    for W, b in layers:
        h = h @ W
        h += b
        np.maximum(h, 0, out=h)
        acts.append(h)
    r = acts[-1] - y
    wn = w / (c * w.sum())
    loss = float(np.sum(wn[:, None] * r * r))
    g = (2 * wn)[:, None] * r  # dL/da_L
    grads = [None] * len(layers)
    for i in range(len(layers) - 1, -1, -1):
        g = g * (acts[i + 1] > 0)  # through the ReLU (derivative 0 at 0, as torch)
        gW = acts[i].T @ g
        gb = g.sum(axis=0)
        grads[i] = (gW, gb)
        if i:
            g = g @ layers[i][0].T
    return loss, grads


class _NumpyAdam:
    """torch.optim.Adam's update, on a list of arrays (same formula, same defaults)."""

    def __init__(self, params):
        self.m = [np.zeros_like(p) for p in params]
        self.v = [np.zeros_like(p) for p in params]
        self.t = 0

    def step(self, params, grads, lr):
        b1, b2 = ADAM_BETAS
        self.t += 1
        bc1 = 1 - b1 ** self.t
        bc2s = math.sqrt(1 - b2 ** self.t)
        for p, g, m, v in zip(params, grads, self.m, self.v):
            m *= b1
            m += (1 - b1) * g
            v *= b2
            v += (1 - b2) * (g * g)
            denom = np.sqrt(v) / bc2s + ADAM_EPS
            p -= (lr / bc1) * m / denom


def lr_at(step: int, steps: int, lr: float = LR) -> float:
    if step < WARMUP:
        return lr * (step + 1) / (WARMUP + 1)
    t = (step - WARMUP) / max(1, steps - WARMUP)
    return lr * (MIN_LR_RATIO + (1 - MIN_LR_RATIO) * 0.5 * (1 + math.cos(math.pi * min(t, 1.0))))


def _batches(n: int, steps: int, batch: int, seed: int):
    """Indices of each step's mini-batch into the fine-tuning subset (both backends use these)."""
    rng = np.random.default_rng([seed, 77])
    if batch >= n:
        return [None] * steps
    return [rng.integers(0, n, batch) for _ in range(steps)]


def _finetune_numpy(layers, x, y, w, steps, seed, lr, batch, qat_dtype, qat_from):
    params = [np.array(t, np.float32) for W, b in layers for t in (W, b)]
    adam = _NumpyAdam(params)
    history = []
    for step, idx in enumerate(_batches(x.shape[0], steps, batch, seed)):
        xb, yb, wb = (x, y, w) if idx is None else (x[idx], y[idx], w[idx])
        pairs = [(params[2 * i], params[2 * i + 1]) for i in range(len(params) // 2)]
        if qat_dtype != "float32" and step >= qat_from:
            pairs = [(_quantize_tensor(W, qat_dtype), _quantize_tensor(b, qat_dtype)) for W, b in pairs]
        loss, grads = loss_and_grads(pairs, xb, yb, wb)
        adam.step(params, [t for gw, gb in grads for t in (gw, gb)], lr_at(step, steps, lr))
        history.append(loss)
    return [(params[2 * i], params[2 * i + 1]) for i in range(len(params) // 2)], history


def _torch_quantize(t, dtype):
    import torch

    if dtype == "float16":
        return t.clamp(-65504, 65504).half().float()
    m = t.detach().abs().max()
    s = torch.where(m >= 2.0 ** -100, m / 127.0, torch.ones_like(m))
    q = torch.clamp(torch.round(t / s), -127, 127) * s
    return torch.where(m >= 2.0 ** -100, q, torch.zeros_like(t))


def _finetune_torch(layers, x, y, w, steps, seed, lr, batch, qat_dtype, qat_from):
    import torch

    params = [torch.tensor(np.array(t, np.float32), requires_grad=True) for W, b in layers for t in (W, b)]
    opt = torch.optim.Adam(params, lr=lr, betas=ADAM_BETAS, eps=ADAM_EPS)
    xt, yt, wt = torch.from_numpy(x), torch.from_numpy(y), torch.from_numpy(w)
    history = []
    for step, idx in enumerate(_batches(x.shape[0], steps, batch, seed)):
        if idx is None:
            xb, yb, wb = xt, yt, wt
        else:
            it = torch.from_numpy(idx)
            xb, yb, wb = xt[it], yt[it], wt[it]
        qat = qat_dtype != "float32" and step >= qat_from
        h = xb
        for i in range(len(params) // 2):
            W, b = params[2 * i], params[2 * i + 1]
            if qat:  # straight-through: forward on rounded weights, gradient to the float ones
                W = W + (_torch_quantize(W, qat_dtype) - W).detach()
                b = b + (_torch_quantize(b, qat_dtype) - b).detach()
            h = torch.relu(h @ W + b)
        wn = wb / (yb.shape[1] * wb.sum())
        loss = (wn[:, None] * (h - yb) ** 2).sum()
        for g in opt.param_groups:
            g["lr"] = lr_at(step, steps, lr)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        history.append(float(loss.detach()))
    out = [p.detach().numpy().copy() for p in params]
    return [(out[2 * i], out[2 * i + 1]) for i in range(len(out) // 2)], history


class _SingleThreaded:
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


def finetune_layers(layers, x, y, steps: int, seed: int = 0, weights=None, lr: float = LR,
                    batch: int = BATCH, qat_dtype: str = "float32", backend: str = "auto"):
    """Fine-tune a mainNet on (x, y) with Adam; returns (float32 layers, loss per step).

    ``weights`` (N,) default to 1 (plain mapped-domain MSE); ``backend`` is "auto" (torch if importable,
    else numpy; BRDFZ_NO_TORCH=1 forces numpy), "torch" or "numpy". The last QAT_FRACTION of the
    steps train through ``qat_dtype`` rounding when it is not float32.
    """
    x = np.ascontiguousarray(x, np.float32)
    y = np.ascontiguousarray(y, np.float32)
    w = np.ones(x.shape[0], np.float32) if weights is None else np.ascontiguousarray(weights, np.float32)
    layers = [(np.asarray(W, np.float32), np.asarray(b, np.float32)) for W, b in layers]
    if steps <= 0:
        return [(W.copy(), b.copy()) for W, b in layers], []
    if backend == "auto":
        backend = "torch" if torch_available() else "numpy"
    qat_from = steps - int(round(QAT_FRACTION * steps)) if qat_dtype != "float32" else steps
    run = {"torch": _finetune_torch, "numpy": _finetune_numpy}.get(backend)
    if run is None:
        raise BrdfzError(f"unknown fine-tuning backend {backend!r}")
    with _SingleThreaded(backend == "torch"):
        return run(layers, x, y, w, int(steps), seed, lr, batch, qat_dtype, qat_from)


def mapped_rmse(layers, x, y) -> float:
    d = mainnet_eval_numpy(layers, x).astype(np.float64) - np.asarray(y, np.float64)
    return float(np.sqrt(np.mean(d * d)))


# ------------------------------------------------------------------------------------ hyperNet

_HYPER_SESSIONS: dict = {}
_LOCK = threading.Lock()


def mainnet_widths(runtime) -> tuple[int, ...]:
    spec = runtime.manifest.get("mainnet") or {}
    return tuple(int(v) for v in spec.get("widths", DEFAULT_WIDTHS))


def _hypernet_session(runtime):
    if not hasattr(runtime, "manifest") or not runtime.has("hypernet"):
        raise ModelError(f"model {getattr(runtime, 'name', '?')!r} has no hyperNet (hypernet.onnx): mainnet "
                         "mode needs one (brdfz train-hypernet)", getattr(runtime, "folder", None))
    spec = runtime.manifest.get("mainnet") or {}
    distilled_from = spec.get("decoder_sha256")
    current = runtime.manifest.get("decoder_sha256")
    if distilled_from and current and distilled_from != current:
        raise ModelError("the hyperNet was distilled from another decoder than this model's: rerun "
                         "brdfz train-hypernet", runtime.folder)
    path = os.path.join(runtime.folder, runtime.manifest["files"]["hypernet"])
    try:
        st = os.stat(path)
    except OSError as e:
        raise ModelError(f"cannot read the hyperNet: {e.strerror}", path) from None
    key = (os.path.abspath(path), st.st_size, st.st_mtime_ns, runtime.threads)
    with _LOCK:
        sess = _HYPER_SESSIONS.get(key)
        if sess is None:
            from .session import make_session

            with open(path, "rb") as f:
                sess = make_session(f.read(), runtime.threads)
            _HYPER_SESSIONS[key] = sess
    return sess


def hypernet_layers(runtime, z) -> list[tuple[np.ndarray, np.ndarray]]:
    """Latent z (d,) -> the hyperNet's mainNet layers (float32)."""
    sess = _hypernet_session(runtime)
    z = np.asarray(z, np.float32).reshape(1, -1)
    params = sess.run(None, {sess.get_inputs()[0].name: z})[0]
    return unflatten_params(params, mainnet_widths(runtime))


def _subset(n: int, k: int, seed: int, salt: int) -> np.ndarray:
    if n <= k:
        return np.arange(n)
    return np.sort(np.random.default_rng([seed, salt]).choice(n, size=k, replace=False))


def mainnet_from_latent(runtime, z, x, y, settings, dense=None):
    """hyperNet(z) -> fine-tune on the observations (x, y) -> round to ``settings.mainnet_dtype``.

    ``dense`` (x, y), when given, are points of the source's own continuous BRDF
    (:func:`interpolant_points`) added to the fine-tuning set: an RGL file's ~7,000 adaptive
    samples leave grazing angles nearly empty, where a net fitted to them alone can overshoot by
    1e4x (irid_flake_paint2: 20 dB below NPF), while the file's interpolation, which renderers
    use, defines the BRDF there. The reported errors stay those on the observations.

    Returns (stored float32 layers, info) where info holds plain numbers for the entry's
    ``errors`` metadata: mapped-domain RMSE of the hyperNet output and of the stored mainNet
    (both measured after the storage rounding, on up to EVAL_POINTS observations), and whether
    the fine-tuning started from the hyperNet output (1) or from a generic random mainNet (0,
    when that fits the observations better, e.g. a latent far outside the training distribution).
    """
    dtype = getattr(settings, "mainnet_dtype", "float16")
    steps = int(getattr(settings, "finetune_steps", 300))
    seed = int(getattr(settings, "seed", 0))
    if dtype not in DTYPES:
        raise BrdfzError(f"unknown mainnet dtype {dtype!r} (one of {', '.join(DTYPES)})")
    x = np.ascontiguousarray(x, np.float32)
    y = np.ascontiguousarray(y, np.float32)
    init = hypernet_layers(runtime, z)
    ev = _subset(x.shape[0], EVAL_POINTS, seed, 2)
    xe, ye = x[ev], y[ev]
    init_q = _stored_or_none(init, dtype)
    info = {"hypernet_mapped_rmse": _rmse_or_inf(init_q, xe, ye)}
    tr = _subset(x.shape[0], FINETUNE_POINTS, seed, 1)
    xt, yt = x[tr], y[tr]
    if dense is not None and len(dense[0]):
        xt = np.concatenate([xt, np.asarray(dense[0], np.float32)])
        yt = np.concatenate([yt, np.asarray(dense[1], np.float32)])
    layers, info = _finetune(runtime, z, init, xt, yt, xe, ye, steps, seed, dtype, info,
                             PRIOR_POINTS if xt.shape[0] < FINETUNE_POINTS else 0)
    y_known = y if dense is None else np.concatenate([y, np.asarray(dense[1], np.float32)])
    if steps > 0 and _extrapolates_wildly(layers, y_known):
        # Observations that leave parts of the domain uncovered (an RGL file's adaptive pattern)
        # can let the ReLU net grow without bound there; anchor those parts to the decoder.
        layers, info = _finetune(runtime, z, init, xt, yt, xe, ye, steps, seed, dtype, info,
                                 FALLBACK_PRIOR_POINTS)
        info["prior_points"] = FALLBACK_PRIOR_POINTS
    return layers, {k: float(f"{v:.5g}") for k, v in info.items() if np.isfinite(v)}


def _extrapolates_wildly(layers, y_obs) -> bool:
    """True when the net predicts, somewhere on the MERL grid, far above anything observed."""
    from .model import merl_grid_features

    yg = mainnet_eval_numpy(layers, merl_grid_features())
    return not np.all(np.isfinite(yg)) or float(yg.max()) > float(np.max(y_obs)) + EXTRAPOLATION_MARGIN


def _finetune(runtime, z, init, xt, yt, xe, ye, steps, seed, dtype, info, prior_points):
    info = dict(info)
    wt = np.ones(xt.shape[0], np.float32)
    if steps > 0 and prior_points > 0:
        # The decoder's prediction where observations are missing: a weak prior (PRIOR_WEIGHT per point).
        xp = uniform_features(np.random.default_rng([seed, 3]), prior_points)
        yp = np.asarray(runtime.decode_mapped(xp, np.asarray(z, np.float32)), np.float32)
        xt, yt = np.concatenate([xt, xp]), np.concatenate([yt, yp])
        wt = np.concatenate([wt, np.full(prior_points, PRIOR_WEIGHT, np.float32)])
    start = init
    generic = init_layers(widths_of(init), seed, y_mean=yt.mean(0))
    if steps > 0 and _weighted_mse(generic, xt, yt, wt) < _weighted_mse(init, xt, yt, wt):
        start = generic
    info["finetune_from_hypernet"] = int(start is init)
    tuned, _hist = finetune_layers(start, xt, yt, steps, seed=seed, weights=wt, qat_dtype=dtype)
    tuned_q = _stored_or_none(tuned, dtype)
    err = _rmse_or_inf(tuned_q, xe, ye)
    layers = tuned_q
    if not err <= info["hypernet_mapped_rmse"]:  # never store something worse than the start
        layers, err = _stored_or_none(init, dtype), info["hypernet_mapped_rmse"]
    if layers is None:
        raise BrdfzError(f"the mainNet has weights that {dtype} cannot store (the hyperNet output is "
                         "unusable and fine-tuning did not recover): try more --finetune-steps")
    info["mainnet_mapped_rmse"] = err
    # Metadata: finite numbers only, 5 significant digits (the entry stays small; no timings, so
    # that the same input and seed give the same archive bytes).
    return layers, info


def _stored_or_none(layers, dtype):
    """The stored form of ``layers`` in ``dtype``, or None if it cannot be stored (NaN, overflow)."""
    if not np.all(np.isfinite(flatten_layers(layers))):
        return None
    try:
        return quantize_layers(layers, dtype)
    except BrdfzError:
        return None


def _rmse_or_inf(layers, x, y) -> float:
    if layers is None:
        return float("inf")
    with np.errstate(all="ignore"):
        v = mapped_rmse(layers, x, y)
    return v if np.isfinite(v) else float("inf")


def _weighted_mse(layers, x, y, w) -> float:
    with np.errstate(all="ignore"):
        d = mainnet_eval_numpy(layers, x).astype(np.float64) - y
        v = float(np.sum(w[:, None] * d * d) / (3 * np.sum(w)))
    return v if np.isfinite(v) else float("inf")


# --------------------------------------------------------------------------------------- decode

_GRAPH_SESSIONS: dict = {}


def mainnet_graph_path(n_layers: int) -> str:
    from ..models.mainnet_graphs import graph_path

    return graph_path(n_layers)


def _graph_session(n_layers: int, threads: int | None = None):
    key = (n_layers, threads)
    with _LOCK:
        sess = _GRAPH_SESSIONS.get(key)
        if sess is None:
            path = mainnet_graph_path(n_layers)
            if not os.path.isfile(path):
                raise ModelError(f"no mainNet graph for {n_layers} layers (brdfz/models/mainnet_graphs)", path)
            from .session import make_session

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
    ``runtime.model.table_from_mapped``, within 5e-6 relative of it up to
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

    from .model import merl_grid_features
    from .session import default_threads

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
