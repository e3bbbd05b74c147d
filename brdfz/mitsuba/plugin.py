"""The ``brdfz`` BSDF of Mitsuba 3: a brdfz entry (or a MERL table) as a material.

    import brdfz.mitsuba, mitsuba as mi
    brdfz.mitsuba.set_variant("llvm_ad_rgb")           # or mi.set_variant(...) then brdfz.mitsuba.register()
    bsdf = mi.load_dict({"type": "brdfz", "filename": "lib.brdfz", "entry": "gold-paint"})

Parameters: ``filename`` (.brdfz archive or MERL .binary), ``entry`` (needed when the archive holds
several BRDFs), ``sampling`` = ``tabulated`` (default: the half-vector warp of
``brdfz.render.sampler``) | ``cosine``, ``interpolation`` = ``linear`` (default) | ``nearest``
(MERL's floor lookup, for table sources).

Evaluation: mainnet entries run their network (spec/FORMAT.md section 10) at every shading point;
latent entries and MERL tables are looked up in the decoded table (``brdfz.render.table``). In
the JIT variants (llvm_ad_rgb, cuda_ad_rgb) everything is written in Dr.Jit: the mainNet as
unrolled fused multiply-adds with the entry's weights as constants, the table as a 4-channel
``Texture3f`` with linear filtering, the sampler as binary searches in its CDF arrays. In scalar
variants the plugin calls the numpy implementation (``brdfz.render``) per sample, which is the
reference the Dr.Jit code matches. ``eval`` returns f_r cos theta_o (Mitsuba's convention), ``pdf``
the density of ``sample`` per solid angle, ``sample`` the weight eval / pdf; all three use the same
code paths, so they agree. Front side only (0 when wi or wo is below the surface).
"""

from __future__ import annotations

import math
import os

import numpy as np

from ..render.material import Brdf, MainnetBrdf, TableBrdf, open_brdf
from ..render.sampler import CosineSampler, SamplerSettings, TabulatedSampler
from .variants import import_mitsuba

mi = import_mitsuba()
import drjit as dr  # noqa: E402

SAMPLINGS = ("tabulated", "cosine")
_CACHE: dict = {}
_CACHE_SIZE = 4


def _prop(props, key, default):
    return props[key] if key in props else default


def load_material(filename: str, entry: str | None, interpolation: str = "linear",
                  sampling: str = "tabulated"):
    """(Brdf, sampler) for a file, cached by path, modification time and options."""
    path = os.path.abspath(filename)
    key = (path, os.stat(path).st_mtime_ns, entry, interpolation, sampling)
    if key not in _CACHE:
        brdf = open_brdf(path, entry or None, interpolation=interpolation)
        if sampling not in SAMPLINGS:
            from ..errors import BrdfzError

            raise BrdfzError(f"unknown sampling {sampling!r} (one of {', '.join(SAMPLINGS)})")
        sampler = TabulatedSampler(brdf) if sampling == "tabulated" else CosineSampler()
        while len(_CACHE) >= _CACHE_SIZE:  # a few materials at a time: memory stays flat over a library
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = (brdf, sampler)
    return _CACHE[key]


# ---------------------------------------------------------------------------------------------
# Dr.Jit evaluation (JIT variants)
# ---------------------------------------------------------------------------------------------

def _rusinkiewicz(wi, wo):
    """(u_h = sqrt(theta_h / (pi/2)), theta_d, phi_d) for local directions (Dr.Jit arrays)."""
    h = dr.normalize(wi + wo)
    sin_h = dr.sqrt(dr.maximum(h.x * h.x + h.y * h.y, 0.0))
    theta_h = dr.atan2(sin_h, h.z)
    phi_h = dr.atan2(h.y, h.x)
    sp, cp = dr.sincos(phi_h)
    tx = cp * wi.x + sp * wi.y          # rotate_z(wi, -phi_h)
    ty = -sp * wi.x + cp * wi.y
    st, ct = dr.sincos(theta_h)
    dx = ct * tx - st * wi.z            # rotate_y(t, -theta_h)
    dz = st * tx + ct * wi.z
    theta_d = dr.atan2(dr.sqrt(dx * dx + ty * ty), dz)
    phi_d = dr.atan2(ty, dx)
    u_h = dr.sqrt(dr.clip(theta_h, 0.0, math.pi / 2) / (math.pi / 2))
    return u_h, theta_d, phi_d


def _expm1(v):
    return dr.select(dr.abs(v) < 1e-3, v + 0.5 * v * v, dr.exp(v) - 1.0)


class _MainnetDr:
    def __init__(self, brdf: MainnetBrdf):
        self.layers = [(W.astype(np.float64).tolist(), b.astype(np.float64).tolist()) for W, b in brdf.layers]

    def fr(self, u_h, theta_d, phi_d):
        s2, c2 = dr.sincos(2.0 * phi_d)
        h = [u_h, theta_d / (math.pi / 2), s2, c2]
        for W, b in self.layers:
            out = []
            for j in range(len(b)):
                acc = mi.Float(b[j])
                for i in range(len(h)):
                    w = W[i][j]
                    if w != 0.0:
                        acc = dr.fma(h[i], w, acc)
                out.append(dr.maximum(acc, 0.0))
            h = out
        v = [0.15 * c for c in h]
        for _ in range(4):
            v = [_expm1(c) for c in v]
        return mi.Color3f(v[0], v[1], v[2])


class _TableDr:
    def __init__(self, brdf: TableBrdf):
        mode = dr.FilterMode.Nearest if brdf.interpolation == "nearest" else dr.FilterMode.Linear
        self.tex = mi.Texture3f(mi.TensorXf(brdf.padded), use_accel=False, filter_mode=mode,
                                wrap_mode=dr.WrapMode.Clamp)
        self.n_pd = brdf.padded.shape[2] - 2

    def fr(self, u_h, theta_d, phi_d):
        pd = phi_d - math.pi * dr.floor(phi_d / math.pi)  # phi_d mod pi
        x = (pd / math.pi * self.n_pd + 1.0) / (self.n_pd + 2)
        r, g, b, w = self.tex.eval(mi.Point3f(x, theta_d / (math.pi / 2), u_h))
        ok = w > 1e-6
        inv = dr.select(ok, dr.rcp(dr.select(ok, w, 1.0)), 0.0)
        return mi.Color3f(r * inv, g * inv, b * inv)


class _SamplerDr:
    """TabulatedSampler's tables in Dr.Jit arrays: the same sample / pdf as its numpy methods."""

    def __init__(self, sampler: TabulatedSampler):
        s = sampler.settings
        self.T, self.U, self.V, self.mix = s.n_theta_i, s.n_u, s.n_v, float(s.cosine_mix)
        a = sampler.arrays()
        self.row_s = mi.Float(a["row_s"])
        self.cell_omega = mi.Float(a["cell_solid_angle"])
        self.mass = mi.Float(a["cell_mass"])
        self.marg = mi.Float(a["marginal_cdf"])
        self.cond = mi.Float(a["conditional_cdf"])

    def _slice(self, wi):
        theta_i = dr.atan2(dr.sqrt(wi.x * wi.x + wi.y * wi.y), wi.z)
        t = dr.clip(dr.floor(theta_i / (math.pi / 2) * self.T), 0, self.T - 1)
        return mi.UInt32(t), dr.atan2(wi.y, wi.x)

    def table_pdf(self, wi, wo, active):
        t, phi_i = self._slice(wi)
        hv = wi + wo
        n = dr.norm(hv)
        ok = active & (wi.z > 0) & (wo.z > 0) & (n > 1e-12)
        h = hv / dr.select(n > 0, n, 1.0)
        theta_h = dr.atan2(dr.sqrt(h.x * h.x + h.y * h.y), h.z)
        u = dr.sqrt(theta_h / (math.pi / 2))
        v = (dr.atan2(h.y, h.x) - phi_i + math.pi) / (2 * math.pi)
        v = v - dr.floor(v)
        a = mi.UInt32(dr.clip(dr.floor(u * self.U), 0, self.U - 1))
        b = mi.UInt32(dr.clip(dr.floor(v * self.V), 0, self.V - 1))
        p_cell = dr.gather(mi.Float, self.mass, (t * self.U + a) * self.V + b, ok)
        denom = dr.gather(mi.Float, self.cell_omega, a, ok) * 4 * dr.dot(wi, h)
        return dr.select(ok & (denom > 0), p_cell / dr.select(denom > 0, denom, 1.0), 0.0)

    def pdf(self, wi, wo, active):
        cos_pdf = dr.maximum(wo.z, 0.0) / math.pi
        return (1 - self.mix) * self.table_pdf(wi, wo, active) + self.mix * cos_pdf

    def sample_table(self, wi, u2, active):
        t, phi_i = self._slice(wi)
        x, y = u2.x, u2.y
        base = t * (self.U + 1)
        a = mi.math.find_interval(self.U + 1, lambda i: dr.gather(mi.Float, self.marg, base + i, active) <= x)
        lo = dr.gather(mi.Float, self.marg, base + a, active)
        hi = dr.gather(mi.Float, self.marg, base + a + 1, active)
        fx = dr.clip((x - lo) / dr.select(hi > lo, hi - lo, 1.0), 0.0, 1.0)
        cbase = (t * self.U + a) * (self.V + 1)
        b = mi.math.find_interval(self.V + 1, lambda i: dr.gather(mi.Float, self.cond, cbase + i, active) <= y)
        lo = dr.gather(mi.Float, self.cond, cbase + b, active)
        hi = dr.gather(mi.Float, self.cond, cbase + b + 1, active)
        fy = dr.clip((y - lo) / dr.select(hi > lo, hi - lo, 1.0), 0.0, 1.0)
        v = (mi.Float(b) + fy) / self.V
        s0 = dr.gather(mi.Float, self.row_s, a, active)
        s1 = dr.gather(mi.Float, self.row_s, a + 1, active)
        theta_h = 2 * dr.asin(dr.sqrt(dr.clip(s0 + fx * (s1 - s0), 0.0, 1.0)))
        st, ct = dr.sincos(theta_h)
        sp, cp = dr.sincos(v * 2 * math.pi - math.pi + phi_i)
        h = mi.Vector3f(st * cp, st * sp, ct)
        return 2 * dr.dot(wi, h) * h - wi


def _cosine_sample(u2):
    """Cosine-weighted hemisphere, the same polar mapping as ``brdfz.render.sampler.cosine_sample``."""
    r = dr.sqrt(u2.x)
    sp, cp = dr.sincos(2 * math.pi * u2.y)
    x, y = r * cp, r * sp
    return mi.Vector3f(x, y, dr.sqrt(dr.maximum(1 - x * x - y * y, 0.0)))


class _CosineDr:
    def pdf(self, wi, wo, active):
        return dr.select(active & (wi.z > 0), dr.maximum(wo.z, 0.0) / math.pi, 0.0)


# ---------------------------------------------------------------------------------------------
# The BSDF
# ---------------------------------------------------------------------------------------------

class BrdfzBSDF(mi.BSDF):
    def __init__(self, props):
        mi.BSDF.__init__(self, props)
        self.filename = str(_prop(props, "filename", ""))
        if not self.filename:
            raise ValueError("brdfz BSDF: the 'filename' parameter is required")
        entry = str(_prop(props, "entry", "")) or None
        interpolation = str(_prop(props, "interpolation", "linear"))
        self.sampling = str(_prop(props, "sampling", "tabulated"))
        self.brdf, self.sampler = load_material(self.filename, entry, interpolation, self.sampling)
        self.jit = dr.is_jit_v(mi.Float)
        if self.jit:
            self.fr_dr = _MainnetDr(self.brdf) if isinstance(self.brdf, MainnetBrdf) else _TableDr(self.brdf)
            self.sampler_dr = _SamplerDr(self.sampler) if isinstance(self.sampler, TabulatedSampler) else _CosineDr()
        flags = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
        self.m_flags = flags
        self.m_components = [flags]

    # ---- JIT
    def _value(self, wi, wo, active):
        """f_r cos theta_o (Color3f), 0 below the horizon."""
        if not self.jit:
            return self._value_np(wi, wo)
        ok = active & (wi.z > 0) & (wo.z > 0)
        u_h, theta_d, phi_d = _rusinkiewicz(wi, wo)
        f = self.fr_dr.fr(u_h, theta_d, phi_d)
        return dr.select(ok, f * wo.z, 0.0)

    def _pdf(self, wi, wo, active):
        if not self.jit:
            return self._pdf_np(wi, wo)
        return dr.select(active & (wi.z > 0), self.sampler_dr.pdf(wi, wo, active), 0.0)

    # ---- scalar: the numpy reference, one direction pair per call
    @staticmethod
    def _np(v):
        return np.array([[float(v[0]), float(v[1]), float(v[2])]])

    def _value_np(self, wi, wo):
        wi_n, wo_n = self._np(wi), self._np(wo)
        f = self.brdf.eval(wi_n, wo_n)[0] * max(float(wo_n[0, 2]), 0.0)
        return mi.Color3f(float(f[0]), float(f[1]), float(f[2]))

    def _pdf_np(self, wi, wo):
        wi_n, wo_n = self._np(wi), self._np(wo)
        if wi_n[0, 2] <= 0:
            return 0.0
        return float(self.sampler.pdf(wi_n, wo_n)[0])

    # ---- the BSDF interface
    def sample(self, ctx, si, sample1, sample2, active=True):
        wi = si.wi
        bs = dr.zeros(mi.BSDFSample3f)
        if self.jit:
            front = active & (wi.z > 0)
            cos_wo = _cosine_sample(sample2)
            if isinstance(self.sampler_dr, _SamplerDr):
                wo = dr.select(sample1 < self.sampler_dr.mix, cos_wo, self.sampler_dr.sample_table(wi, sample2, front))
            else:
                wo = cos_wo
        else:
            front = float(wi[2]) > 0
            wo_n, _ = self.sampler.sample(self._np(wi), np.array([float(sample1)]),
                                          np.array([[float(sample2[0]), float(sample2[1])]]))
            wo = mi.Vector3f(float(wo_n[0, 0]), float(wo_n[0, 1]), float(wo_n[0, 2]))
        pdf = self._pdf(wi, wo, front)
        value = self._value(wi, wo, front)
        ok = front & (pdf > 0) & (wo.z > 0)
        bs.wo = wo
        bs.pdf = dr.select(ok, pdf, 0.0)
        bs.eta = 1.0
        bs.sampled_type = mi.UInt32(+mi.BSDFFlags.GlossyReflection)
        bs.sampled_component = mi.UInt32(0)
        weight = dr.select(ok, value / dr.select(ok, pdf, 1.0), 0.0)
        return bs, mi.Spectrum(weight)

    def eval(self, ctx, si, wo, active=True):
        return mi.Spectrum(self._value(si.wi, wo, active))

    def pdf(self, ctx, si, wo, active=True):
        return self._pdf(si.wi, wo, active)

    def eval_pdf(self, ctx, si, wo, active=True):
        return mi.Spectrum(self._value(si.wi, wo, active)), self._pdf(si.wi, wo, active)

    def traverse(self, callback):
        pass

    def parameters_changed(self, keys):
        pass

    def to_string(self):
        return (f"BrdfzBSDF[filename={self.filename!r}, entry={self.brdf.name!r}, kind={self.brdf.kind}, "
                f"sampling={self.sampling}]")


def register() -> None:
    """Register the ``brdfz`` BSDF with the current Mitsuba variant (call after mi.set_variant)."""
    mi.register_bsdf("brdfz", lambda props: BrdfzBSDF(props))
