"""The explorer's live view: what the page evaluates for each entry, and the page's scene in numpy.

A **mainnet entry** reaches the page as its own stored network (spec/FORMAT.md section 10, 2,259
weights), which the page evaluates on the GPU on a feature grid (``LIVE_GRID``) once per entry. A
**latent entry** reaches it as its own decoder's values (ONNX Runtime, exactly what ``brdfz
decode`` computes) on a coarser feature grid (``DECODED_GRID``), shipped as float16 and uploaded as
the same kind of 3-D texture; no network of its own is evaluated in the browser. Either way the
page then reads a grid of mapped values (the decoder's or the network's output plus the entry's
mapped offset) trilinearly and applies the post-step: spec section 10's output mapping, then the
entry's mean-cos division and per-channel gain, as ``brdfz decode`` applies a latent entry's
decoding options. The polar plot and the slice read the same grid for a latent entry, and the
network itself for a mainnet entry.

A latent is shown by its decoder, not by the hyperNet's mainNet for its latent: the hyperNet (a
distillation of the decoder) renders 15-42 dB from the decoder on real entries, the decoded grid
above 50 dB (docs/explorer.md).

The weights travel packed for the fragment shader: each layer, its widths padded to multiples of
4, as 4-output groups, each group one bias vec4 then one mat4 (4 column vec4s) per 4 inputs, so the
shader does only vec4 and mat4 arithmetic with no dynamic component indexing. Two vec4s follow the
layers: (gain rgb, mean_cos flag) and (mapped offset rgb, 0). A decoded grid travels as float16
RGB, the u (theta_h) index fastest, then v, then w (the texture's layer), with (gain rgb, mean_cos
flag) beside it.

The scene (the page's WebGL2 view and :func:`render_live` here): the orthographic sphere of
``brdfz.bench.render`` (camera at world -X looking at +X, image up +Z, image right -Y), pixel
centres, a pixel is the sphere's when x^2 + y^2 < 1; L = sum_l f_r(w_l, w_o) E_l max(0, n.w_l) over
directional lights (w_l = R d_l, R the view's rotation of the environment): the median-cut lights
of the environment map, or one point light. Rows are bottom-up here, as ``readPixels`` returns them.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass

import numpy as np

from ..archive.correction import entry_decoding
from ..geometry import cos_terms, dirs_to_rusinkiewicz, mean_cosine
from ..mainnet import HALF_PI, mainnet_eval, mainnet_features, map_output, unmap_output

LIVE_RESOLUTION = 256  # canvas pixels of the live sphere
LIVE_LIGHTS = 32  # median-cut lights of the environment in the live view's full frame
FINE_FACTOR = 8  # the page then adds up this many times the lights (256) in batches while idle
# The page evaluates each mainNet once on this grid of its input features (sqrt(theta_h/(pi/2)),
# theta_d/(pi/2), phi_d/pi periodic) and interpolates it: per-pixel network evaluation runs at about
# 1e5 points/s in software WebGL, too slow for a live 256x256 sphere under 32 lights (1.6M points).
# A ReLU net is piecewise linear in its features, so trilinear interpolation on its own inputs is
# close: 50-64 dB against per-pixel evaluation (docs/explorer.md).
LIVE_GRID = (48, 24, 12)
# A latent entry's decoded values travel in the page, so their grid is sized for the page's size
# budget: 9,600 nodes are 77 KB per entry as base64 float16 (6.1 MB for 80 latents; the network
# grid's 13,824 would be 8.8 MB). Measured on 84 latents against the decoder evaluated per pixel,
# it has the best median (58.2 dB) and tenth percentile of the sizes up to 9,600 nodes, and a worst
# case (41.1 dB) within 1 dB of the best one (32x20x12, whose median is 55.3 dB): theta_h needs the
# finest steps (highlights), phi_d more than 8 (the sheen of fabrics) (benchmarks/explorer_live.py;
# docs/explorer.md).
DECODED_GRID = (48, 20, 10)
POINT_LIGHT = np.array([-0.6, -0.5, 0.62])  # point-light mode before any drag: upper left, camera side
POINT_IRRADIANCE = np.pi  # a white Lambertian (f_r = 1/pi) then shows radiance cos(theta_i)


@dataclass
class LiveNet:
    """f_r(wi, wo) = gain * unmap(mainNet(x(wi, wo)) + offset) [/ mean cos], 0 below the horizon."""

    layers: list  # [(W (in, out), b (out,)), ...] float32, the values the page gets
    gain: np.ndarray  # (3,) linear per-channel factor
    offset: np.ndarray  # (3,) added to the mapped output
    mean_cos: bool  # divide by max(0.5 (cos theta_i + cos theta_o), 1e-3)
    source: str  # what the page shows, in its words

    def fr(self, wi, wo) -> np.ndarray:
        """(N, 3) f_r at unit directions wi, wo (N, 3) in the local frame (normal +z)."""
        wi = np.asarray(wi, np.float64).reshape(-1, 3)
        wo = np.asarray(wo, np.float64).reshape(-1, 3)
        th, td, pd = dirs_to_rusinkiewicz(wi, wo)
        return self._post(self.mapped(th, td, pd), wi[:, 2], wo[:, 2])

    def brdf(self, theta_h, theta_d, phi_d) -> np.ndarray:
        """(N, 3) f_r at Rusinkiewicz angles (the form ``PointSphere`` and the albedo take)."""
        th, td, pd = (np.asarray(a, np.float64).ravel() for a in np.broadcast_arrays(theta_h, theta_d, phi_d))
        ci, co = cos_terms(th, td, pd)
        return self._post(self.mapped(th, td, pd), ci, co)

    def mapped(self, th, td, pd) -> np.ndarray:
        """(N, 3) mapped output before the offset."""
        return mainnet_eval(self.layers, mainnet_features(th, td, pd))

    def _post(self, y, ci, co):
        f = unmap_output(np.asarray(y, np.float64) + self.offset)
        if self.mean_cos:
            f /= mean_cosine(ci, co)[:, None]
        f *= self.gain
        f[(ci <= 0) | (co <= 0)] = 0.0
        return f


def grid_nodes(grid):
    """(theta_h, theta_d, phi_d) (nu*nv*nw,) of the grid's nodes, index order (u, v, w): node (i, j, k)
    at features sqrt(theta_h/(pi/2)) = i/(nu-1), theta_d/(pi/2) = j/(nv-1), phi_d/pi = k/nw."""
    nu, nv, nw = (int(g) for g in grid)
    u, v, w = np.meshgrid(np.arange(nu) / (nu - 1), np.arange(nv) / (nv - 1), np.arange(nw) / nw, indexing="ij")
    return HALF_PI * u.ravel() ** 2, HALF_PI * v.ravel(), np.pi * w.ravel()


def grid_lookup(table: np.ndarray, th, td, pd) -> np.ndarray:
    """(N, 3) trilinear interpolation of ``table`` (nu, nv, nw, 3) at Rusinkiewicz angles, as the
    page's texture unit reads it: node i of nu at texel centre i, clamped at the ends of u and v,
    phi_d periodic with period pi (the features hold 2 phi_d)."""
    nu, nv, nw = table.shape[:3]
    fu = np.sqrt(np.clip(th, 0, None) / HALF_PI) * (nu - 1)
    fv = np.asarray(td) / HALF_PI * (nv - 1)
    fw = np.mod(pd, np.pi) / np.pi * nw
    i0 = np.clip(np.floor(fu).astype(int), 0, nu - 2)
    j0 = np.clip(np.floor(fv).astype(int), 0, nv - 2)
    k0 = np.floor(fw).astype(int) % nw
    a, b = np.clip(fu - i0, 0, 1)[:, None], np.clip(fv - j0, 0, 1)[:, None]
    c = (fw - np.floor(fw))[:, None]
    y = 0.0
    for di, wa in ((0, 1 - a), (1, a)):
        for dj, wb in ((0, 1 - b), (1, b)):
            for k, wc in ((k0, 1 - c), ((k0 + 1) % nw, c)):
                y = y + wa * wb * wc * table[i0 + di, j0 + dj, k]
    return y


class GridNet(LiveNet):
    """A mainNet read the page's way: its mapped output tabulated on ``grid`` nodes of the features
    (on the GPU, ``table_frag.glsl``) and interpolated trilinearly, then the same post-step."""

    def __init__(self, net: LiveNet, grid=LIVE_GRID):
        super().__init__(net.layers, net.gain, net.offset, net.mean_cos, net.source)
        self.grid = tuple(int(g) for g in grid)
        x = mainnet_features(*grid_nodes(self.grid))
        self.table = mainnet_eval(net.layers, x).astype(np.float64).reshape(*self.grid, 3)

    def mapped(self, th, td, pd) -> np.ndarray:
        return grid_lookup(self.table, th, td, pd)


class DecodedGrid(LiveNet):
    """A latent entry as the page shows it: at ``grid`` nodes, its decoder's output plus the entry's
    mapped offset, unmapped with its model's own value mapping (``LatentSpace``: what ``brdfz
    decode`` computes) and mapped back to spec section 10's units (the page's one output mapping;
    the identity for the shipped models), rounded to float16 as the page gets it; read trilinearly,
    then the unmap, the mean-cos form and the gain."""

    def __init__(self, space, z, correction=None, mean_cos=False, grid=DECODED_GRID, residual=None):
        from .space import residual_at

        gain, offset = np.ones(3), np.zeros(3)
        if correction is not None:
            c = np.asarray(correction, np.float64)
            gain, offset = np.exp(c[:3]), c[3:6]
        self.grid = tuple(int(g) for g in grid)
        nodes = grid_nodes(self.grid)
        y = space.mapped(z, *nodes) + offset
        if residual is not None:  # a residual network belongs to the decoder's output
            y = y + residual_at(residual, *nodes)
        with np.errstate(over="ignore"):
            y = map_output(space.unmap(y))
        lim = float(np.finfo(np.float16).max)
        self.table = np.clip(y, -lim, lim).astype(np.float16).reshape(*self.grid, 3)
        super().__init__(None, gain, np.zeros(3), bool(mean_cos),
                         "its decoder's values on a {}x{}x{} feature grid".format(*self.grid))

    def mapped(self, th, td, pd) -> np.ndarray:
        return grid_lookup(self.table.astype(np.float64), th, td, pd)


class DecoderNet(LiveNet):
    """A latent entry as ``brdfz decode`` gives it: its decoder evaluated at every point (the
    reference the page's decoded grid is measured against)."""

    def __init__(self, space, z, correction=None, mean_cos=False, residual=None):
        super().__init__(None, np.ones(3), np.zeros(3), bool(mean_cos), "its decoder, per point")
        self.space, self.z, self.correction = space, np.asarray(z, np.float32), correction
        self.residual = residual

    def fr(self, wi, wo) -> np.ndarray:
        th, td, pd = dirs_to_rusinkiewicz(np.asarray(wi, np.float64).reshape(-1, 3),
                                          np.asarray(wo, np.float64).reshape(-1, 3))
        return self.brdf(th, td, pd)

    def brdf(self, theta_h, theta_d, phi_d) -> np.ndarray:
        return self.space.fr(self.z, theta_h, theta_d, phi_d, self.mean_cos, self.correction, self.residual)


def entry_decoder(entry, archive=None, space=None) -> DecoderNet:
    from .space import space_for_entry

    correction, mean_cos = entry_decoding(entry)
    return DecoderNet(space or space_for_entry(entry, archive), entry.z, correction, mean_cos, entry.residual_layers)


def entry_view(entry, archive=None, space=None, grid=DECODED_GRID) -> LiveNet:
    """What the page shows for a latent or mainnet entry (the page's model of it, in numpy).
    ``space``: the latent's model (``space_for_entry``), when the caller has it."""
    from ..archive import MainnetEntry
    from .space import space_for_entry

    if isinstance(entry, MainnetEntry):
        return mainnet_net(entry)
    correction, mean_cos = entry_decoding(entry)
    return DecodedGrid(space or space_for_entry(entry, archive), entry.z, correction, mean_cos, grid,
                       entry.residual_layers)


def mainnet_net(entry) -> LiveNet:
    return LiveNet([(np.asarray(W, np.float32), np.asarray(b, np.float32)) for W, b in entry.layers],
                   np.ones(3), np.zeros(3), False, f"its own mainNet ({'-'.join(map(str, entry.widths))}, "
                   f"stored as {entry.dtype})")


def entry_net(entry, archive=None) -> LiveNet:
    """An entry as one mainNet: a mainnet entry's own network; for a latent entry the hyperNet's
    mainNet for its latent (``hypernet_layers``) with the entry's decoding options. The page no
    longer shows latents this way (see the module doc); kept to measure against, and to make mainNet
    entries of latents."""
    from ..archive import MainnetEntry
    from ..runtime.entry_table import runtime_for
    from ..errors import ModelError
    from ..runtime.mainnet import hypernet_layers
    from .space import _shipped_runtime, model_key

    if isinstance(entry, MainnetEntry):
        return mainnet_net(entry)
    try:
        layers = hypernet_layers(runtime_for(entry, archive), entry.z)
    except ModelError:
        # a decoder embedded in the archive carries no hyperNet; the shipped copy of the same model may
        shipped = _shipped_runtime(model_key(entry))
        if shipped is None or not shipped.has("hypernet"):
            raise
        layers = hypernet_layers(shipped, entry.z)
    correction, mean_cos = entry_decoding(entry)
    gain, offset = np.ones(3), np.zeros(3)
    if correction is not None:
        c = np.asarray(correction, np.float64)
        gain, offset = np.exp(c[:3]), c[3:6].copy()
    return LiveNet(layers, gain, offset, bool(mean_cos), "the hyperNet's mainNet for its latent")


def _pad4(n: int) -> int:
    return (int(n) + 3) // 4


def pack_net(net: LiveNet) -> tuple[np.ndarray, list[int]]:
    """(float32 array of vec4s, layer widths in vec4 groups) in the shader's layout (module doc)."""
    widths = [int(net.layers[0][0].shape[0])] + [int(W.shape[1]) for W, _ in net.layers]
    groups = [_pad4(w) for w in widths]
    out = []
    for (W, b), gi, go in zip(net.layers, groups[:-1], groups[1:]):
        Wp = np.zeros((4 * gi, 4 * go), np.float32)
        Wp[:W.shape[0], :W.shape[1]] = W
        bp = np.zeros(4 * go, np.float32)
        bp[:b.size] = b
        for g in range(go):
            out.append(bp[4 * g:4 * g + 4])
            for k in range(gi):
                # mat4(c0, c1, c2, c3) * a = sum_m c_m a[m]: column m holds input 4k+m's weights
                out.append(Wp[4 * k:4 * k + 4, 4 * g:4 * g + 4].ravel())
    out.append(np.r_[np.float32(net.gain), np.float32(1.0 if net.mean_cos else 0.0)].astype(np.float32))
    out.append(np.r_[np.float32(net.offset), np.float32(0.0)].astype(np.float32))
    return np.concatenate(out).astype("<f4"), groups


def packed_b64(net: LiveNet) -> tuple[str, list[int]]:
    flat, groups = pack_net(net)
    return base64.b64encode(flat.tobytes()).decode("ascii"), groups


def grid_b64(view: DecodedGrid) -> str:
    """The decoded grid as the page gets it: little-endian float16 RGB, u fastest, then v, then w."""
    flat = np.ascontiguousarray(view.table.transpose(2, 1, 0, 3)).astype("<f2")
    return base64.b64encode(flat.tobytes()).decode("ascii")


def post_values(view: LiveNet) -> list:
    """(gain rgb, mean-cos flag) of a decoded grid, float32-exact (its offset is in the grid)."""
    return [float(np.float32(v)) for v in view.gain] + [1.0 if view.mean_cos else 0.0]


# --- the scene --------------------------------------------------------------------------------

def live_lights(envmap, n: int = LIVE_LIGHTS) -> dict:
    """The environment's median-cut lights as the page gets them (float32-exact values)."""
    lights = envmap.lights(n)
    return {"directions": [[float(np.float32(v)) for v in d] for d in lights.directions],
            "irradiance": [[float(np.float32(v)) for v in e] for e in lights.irradiance]}


def point_lights() -> dict:
    d = POINT_LIGHT / np.linalg.norm(POINT_LIGHT)
    return {"directions": [[float(np.float32(v)) for v in d]],
            "irradiance": [[float(np.float32(POINT_IRRADIANCE))] * 3]}


def rotation(yaw: float, pitch: float) -> np.ndarray:
    """The view's rotation of the lights: ``pitch`` about the camera's right axis (world -Y) after
    ``yaw`` about world +Z (radians). Rows are what the page's mat3 columns hold, transposed."""
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, -sp], [0.0, 1.0, 0.0], [sp, 0.0, cp]])  # about -Y by pitch
    return ry @ rz


def sphere_pixels(resolution: int = LIVE_RESOLUTION):
    """(mask (R, R) bottom-up rows, world normals (P, 3) of the masked pixels in row-major order)."""
    r = int(resolution)
    c = (np.arange(r) + 0.5) / r * 2 - 1
    x = np.broadcast_to(c[None, :], (r, r))
    y = np.broadcast_to(c[:, None], (r, r))  # row 0 at the bottom, as gl_FragCoord
    mask = x * x + y * y < 1.0
    xs, ys = x[mask], y[mask]
    zs = np.sqrt(1.0 - xs * xs - ys * ys)
    n = np.stack([-zs, -xs, ys], axis=-1)  # x * right(-Y) + y * up(+Z) - z * forward(+X)
    return mask, n / np.linalg.norm(n, axis=1, keepdims=True)


def _frames(n):
    helper = np.where(np.abs(n[:, 2:3]) < 0.9, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
    t = np.cross(helper, n)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return t, np.cross(n, t)


def render_live(net: LiveNet, lights: dict, rot=None, resolution: int = LIVE_RESOLUTION) -> np.ndarray:
    """(R, R, 3) linear radiance of the page's scene, bottom-up rows, 0 outside the sphere."""
    mask, n = sphere_pixels(resolution)
    t, b = _frames(n)
    wo = np.array([-1.0, 0.0, 0.0])
    wo_l = np.stack([t @ wo, b @ wo, n @ wo], axis=-1)
    R = np.eye(3) if rot is None else np.asarray(rot, np.float64)
    acc = np.zeros((n.shape[0], 3))
    for d, e in zip(lights["directions"], lights["irradiance"]):
        wl = R @ np.asarray(d, np.float64)
        ci = n @ wl
        lit = np.nonzero((ci > 0) & (wo_l[:, 2] > 0))[0]
        if lit.size == 0:
            continue
        wi_l = np.stack([t[lit] @ wl, b[lit] @ wl, ci[lit]], axis=-1)
        acc[lit] += net.fr(wi_l, wo_l[lit]) * ci[lit, None] * np.asarray(e, np.float64)
    out = np.zeros((int(resolution), int(resolution), 3))
    out[mask] = acc
    return out


# --- the plots ----------------------------------------------------------------------------------

def incidence_plane(theta_i_deg: float, theta_o_deg) -> tuple[np.ndarray, np.ndarray]:
    """(wi, wo) of the polar plot: wi at theta_i on the -x side, wo at signed theta_o in the x-z plane
    (theta_o = +theta_i is the mirror direction)."""
    ti = np.radians(float(theta_i_deg))
    to = np.radians(np.asarray(theta_o_deg, np.float64))
    wi = np.broadcast_to(np.array([-np.sin(ti), 0.0, np.cos(ti)]), to.shape + (3,))
    wo = np.stack([np.sin(to), np.zeros_like(to), np.cos(to)], axis=-1)
    return wi, wo


def slice_angles(n: int, phi_d_deg: float):
    """(theta_h, theta_d, phi_d) (n*n,) of the slice image: pixel centres, theta_h along x (columns),
    theta_d along y (rows, row 0 = theta_d near 0), both 0..90 degrees."""
    c = (np.arange(n) + 0.5) / n * (np.pi / 2)
    td, th = np.meshgrid(c, c, indexing="ij")
    return th.ravel(), td.ravel(), np.full(n * n, np.radians(float(phi_d_deg)))
