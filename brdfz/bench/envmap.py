"""Environment maps: equirectangular (latitude-longitude) linear RGB, and the lights drawn from them.

Orientation (the same for user files, the shared light probes and the embedded default):
world +Z is up. Pixel (row v, column u) of an H x W map covers polar angle
theta in [v, v+1) * pi/H from +Z (row 0 = zenith, last row = nadir) and azimuth
phi in [u, u+1) * 2 pi/W, direction = (sin theta cos phi, sin theta sin phi, cos theta):
azimuth 0 (the map's left edge) is +X, azimuth 90 degrees (a quarter in) is +Y. This is pbrt's
latitude-longitude convention. The camera of ``render`` looks from azimuth 180 degrees (the map's
centre column) towards the origin, so a mirror sphere shows the centre of the map, unflipped.

Lights: a deterministic median cut (Debevec 2005) of the map's energy (luminance x solid angle)
into ``n`` regions; each region becomes one directional light at its energy centroid carrying the
region's total solid-angle-weighted radiance (an irradiance per RGB channel). Same map, same lights.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field

import numpy as np

from ..errors import BrdfzError

LUMA = np.array([0.2126, 0.7152, 0.0722])


@dataclass
class Envmap:
    name: str
    pixels: np.ndarray  # (H, W, 3) float32 linear RGB
    source: str = ""  # path, or "embedded"
    _lights: dict = field(default_factory=dict, repr=False)

    @property
    def shape(self):
        return self.pixels.shape[:2]

    def digest(self) -> str:
        return hashlib.sha256(np.ascontiguousarray(self.pixels, dtype="<f4").tobytes()).hexdigest()[:16]

    def lights(self, n: int = 256) -> "Lights":
        if n not in self._lights:
            self._lights[n] = median_cut_lights(self.pixels, n)
        return self._lights[n]


@dataclass
class Lights:
    directions: np.ndarray  # (N, 3) unit vectors (world, +Z up), towards the light
    irradiance: np.ndarray  # (N, 3) sum of radiance x solid angle of the region, per channel
    regions: np.ndarray  # (N, 4) int: v0, v1, u0, u1 (pixel rows/columns, half-open)

    def __len__(self):
        return self.directions.shape[0]


def pixel_directions(h: int, w: int) -> np.ndarray:
    """(H, W, 3) unit direction of every pixel centre."""
    theta = (np.arange(h) + 0.5) * np.pi / h
    phi = (np.arange(w) + 0.5) * 2 * np.pi / w
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    return np.stack(np.broadcast_arrays(st * np.cos(phi)[None, :], st * np.sin(phi)[None, :], ct), axis=-1)


def pixel_solid_angles(h: int, w: int) -> np.ndarray:
    """(H, 1) exact solid angle of one pixel of each row (they sum to 4 pi over the map)."""
    edges = np.cos(np.arange(h + 1) * np.pi / h)
    return ((edges[:-1] - edges[1:]) * 2 * np.pi / w)[:, None]


def direction_to_pixel(d: np.ndarray, h: int, w: int):
    """Unit directions (..., 3) -> (row, column) of the pixel containing them."""
    d = np.asarray(d, dtype=np.float64)
    theta = np.arccos(np.clip(d[..., 2], -1, 1))
    phi = np.mod(np.arctan2(d[..., 1], d[..., 0]), 2 * np.pi)
    v = np.clip(np.floor(theta / np.pi * h), 0, h - 1).astype(np.int64)
    u = np.clip(np.floor(phi / (2 * np.pi) * w), 0, w - 1).astype(np.int64)
    return v, u


def median_cut_lights(pixels: np.ndarray, n: int = 256) -> Lights:
    """Median cut of the map into (at most) ``n`` regions of equal energy; ``n`` a power of two."""
    if n < 1 or (n & (n - 1)) != 0:
        raise BrdfzError(f"the number of lights must be a power of two, got {n}")
    img = np.asarray(pixels, dtype=np.float64)
    h, w, _ = img.shape
    domega = pixel_solid_angles(h, w)
    energy = (img @ LUMA) * domega  # (H, W)
    energy = np.clip(energy, 0, None)
    # Summed-area table for region energies; cumulative sums along rows/columns for medians.
    sat = np.zeros((h + 1, w + 1))
    sat[1:, 1:] = energy.cumsum(0).cumsum(1)

    def total(v0, v1, u0, u1):
        return sat[v1, u1] - sat[v0, u1] - sat[v1, u0] + sat[v0, u0]

    sin_row = np.sin((np.arange(h) + 0.5) * np.pi / h)
    regions = [(0, h, 0, w)]
    for _ in range(int(np.log2(n))):
        nxt = []
        for (v0, v1, u0, u1) in regions:
            e = total(v0, v1, u0, u1)
            if e <= 0:
                continue  # dark region: dropped
            height = (v1 - v0) * np.pi / h
            width = (u1 - u0) * 2 * np.pi / w * float(sin_row[v0:v1].max())
            split_rows = (height >= width and v1 - v0 > 1) or u1 - u0 == 1
            if v1 - v0 == 1 and u1 - u0 == 1:
                nxt.append((v0, v1, u0, u1))
                continue
            if split_rows:
                cum = np.array([total(v0, v, u0, u1) for v in range(v0 + 1, v1)])
                k = v0 + 1 + int(np.argmin(np.abs(cum - e / 2)))
                nxt += [(v0, k, u0, u1), (k, v1, u0, u1)]
            else:
                cum = np.array([total(v0, v1, u0, u) for u in range(u0 + 1, u1)])
                k = u0 + 1 + int(np.argmin(np.abs(cum - e / 2)))
                nxt += [(v0, v1, u0, k), (v0, v1, k, u1)]
        regions = nxt
    dirs = pixel_directions(h, w)
    out_d, out_e, out_r = [], [], []
    for (v0, v1, u0, u1) in regions:
        en = energy[v0:v1, u0:u1]
        if en.sum() <= 0:
            continue
        d = (dirs[v0:v1, u0:u1] * en[..., None]).sum(axis=(0, 1))
        out_d.append(d / np.linalg.norm(d))
        out_e.append((img[v0:v1, u0:u1] * domega[v0:v1, :, None]).sum(axis=(0, 1)))
        out_r.append((v0, v1, u0, u1))
    if not out_d:
        raise BrdfzError("environment map is black: no light to render with")
    return Lights(np.array(out_d), np.array(out_e), np.array(out_r, dtype=np.int64))


# ---------------------------------------------------------------------------------------------
# The embedded default environment (generated, deterministic)

DEFAULT_SIZE = (128, 256)
SUN_DIR = (150.0, 35.0)  # azimuth, elevation in degrees
SUN_RADIUS_DEG = 1.5
SUN_RADIANCE = (1600.0, 1500.0, 1350.0)
AREA_DIR = (240.0, 15.0)
AREA_RADIUS_DEG = 22.0
AREA_RADIANCE = (4.0, 3.4, 2.8)


def _dir(az_deg, el_deg):
    az, el = np.radians(az_deg), np.radians(el_deg)
    return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def default_envmap() -> Envmap:
    """Sky gradient + a sharp small sun + a broad warm area light, 256x128, generated by code.

    Everything is a closed-form function of direction, supersampled 4x4 per pixel (fixed offsets),
    so the map is bit-identical on every run.
    """
    h, w = DEFAULT_SIZE
    ss = 4
    theta = (np.arange(h * ss) + 0.5) * np.pi / (h * ss)
    phi = (np.arange(w * ss) + 0.5) * 2 * np.pi / (w * ss)
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    d = np.stack(np.broadcast_arrays(st * np.cos(phi)[None, :], st * np.sin(phi)[None, :], ct), axis=-1)
    z = d[..., 2]
    # Sky: horizon haze to a deeper zenith blue; ground: dim warm grey; soft blend across the horizon.
    up = np.clip(z, 0, 1)[..., None]
    zenith = np.array([0.22, 0.40, 0.85])
    horizon = np.array([0.85, 0.90, 1.00])
    ground = np.array([0.20, 0.17, 0.14])
    sky = horizon + (zenith - horizon) * np.sqrt(up)
    t = np.clip(0.5 + z / 0.1, 0, 1)[..., None]  # 0 below -3 deg, 1 above +3 deg
    img = ground * (1 - t) + sky * t
    # Sun: a disc with a smooth 0.25-degree rim.
    ang = np.degrees(np.arccos(np.clip(d @ _dir(*SUN_DIR), -1, 1)))
    sun = np.clip((SUN_RADIUS_DEG - ang) / 0.25 + 0.5, 0, 1)
    img = img + sun[..., None] * np.array(SUN_RADIANCE)
    # Broad area light: a soft-edged disc.
    ang = np.degrees(np.arccos(np.clip(d @ _dir(*AREA_DIR), -1, 1)))
    area = np.clip((AREA_RADIUS_DEG - ang) / 4.0 + 0.5, 0, 1)
    img = img + area[..., None] * np.array(AREA_RADIANCE)
    # Box-filter the supersamples (weighted by solid angle, so energy is preserved).
    wsa = np.sin(theta)[:, None, None]
    num = (img * wsa).reshape(h, ss, w, ss, 3).sum(axis=(1, 3))
    den = wsa.reshape(h, ss).sum(axis=1)[:, None, None] * ss
    return Envmap("default", (num / den).astype(np.float32), source="embedded")


def load_envmap(spec: str) -> Envmap:
    """``default`` (the embedded map) or the path of an equirectangular EXR (2:1 aspect)."""
    if spec == "default":
        return default_envmap()
    from .exr import read_exr
    from ..errors import FormatError

    img = read_exr(spec)
    h, w = img.shape[:2]
    if w != 2 * h:
        raise FormatError(f"environment map must be equirectangular (width = 2 x height), got {w}x{h}", spec)
    if np.any(img < 0):
        img = np.clip(img, 0, None)
    if float((img.astype(np.float64) @ LUMA).max()) <= 0:
        raise FormatError("environment map is black", spec)
    return Envmap(os.path.splitext(os.path.basename(spec))[0], img, source=os.path.abspath(spec))


REPORT_PROBES = ("grace.exr", "uffizi.exr")  # the shared light probes README's results report on


def report_envmaps() -> list[Envmap]:
    """The three environments of README "Results": the embedded default, then the shared Grace and
    Uffizi probes (``$BRDFZ_SHARED`` or ``../shared/data/envmaps``). BrdfzError if a probe is missing."""
    from .paths import shared_path

    out = [default_envmap()]
    for probe in REPORT_PROBES:
        p = shared_path("data", "envmaps", probe)
        if p is None:
            raise BrdfzError(f"shared light probe {probe} not found ($BRDFZ_SHARED or ../shared/data/envmaps)")
        out.append(load_envmap(p))
    return out
