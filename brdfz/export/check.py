"""Run exported shader code where it runs (gcc; WebGL2 in headless Chromium) and compare it with the
float64 reference (``brdfz.geometry.dirs_to_rusinkiewicz`` + ``brdfz.mainnet.mainnet_brdf``).

Used by tests/test_export_shader.py and benchmarks/shader_agreement.py.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile

import numpy as np

from ..geometry import cos_terms, dirs_to_rusinkiewicz
from ..mainnet import mainnet_brdf, mainnet_features, unmap_output

C_FLAGS = ("-std=c99", "-pedantic", "-O2", "-Wall", "-Wextra", "-Werror")


# --- the direction pairs ------------------------------------------------------------------------

def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _dir(theta, phi) -> np.ndarray:
    theta, phi = np.broadcast_arrays(np.asarray(theta, np.float64), np.asarray(phi, np.float64))
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1)


def _rotate_towards(v: np.ndarray, angle: np.ndarray, rng) -> np.ndarray:
    """``v`` turned by ``angle`` about a random axis perpendicular to it."""
    a = _unit(np.cross(v, rng.normal(size=v.shape)))
    b = np.cross(a, v)
    return _unit(np.cos(angle)[:, None] * v + np.sin(angle)[:, None] * b)


def direction_pairs(n_random: int = 2048, seed: int = 0) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Named groups of (wi, wo) float32 unit vectors (N, 3), the hard cases included.

    Pairs where h is within float32 noise of the normal but not exactly on it are left out: there
    phi_h, and with it phi_d, is undetermined in any precision (a network need not be symmetric
    about theta_h = 0), so no float32 evaluation can follow the float64 one.
    """
    rng = np.random.default_rng(seed)
    groups: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def add(name, wi, wo):
        groups[name] = (_unit(np.asarray(wi, np.float64)).astype(np.float32),
                        _unit(np.asarray(wo, np.float64)).astype(np.float32))

    # uniform over the upper hemisphere (cos-weighted would favour the well-behaved middle)
    add("random", _dir(np.arccos(rng.uniform(0.02, 1, n_random)), rng.uniform(0, 2 * np.pi, n_random)),
        _dir(np.arccos(rng.uniform(0.02, 1, n_random)), rng.uniform(0, 2 * np.pi, n_random)))
    # wi very close to wo: separations from 1e-2 down to 1e-5 rad, and wi == wo exactly
    k = 256
    wi = _dir(np.arccos(rng.uniform(0.05, 0.99, k)), rng.uniform(0, 2 * np.pi, k))
    sep = 10.0 ** rng.uniform(-5, -2, k)
    add("wi close to wo", wi, _rotate_towards(wi, sep, rng))
    add("wi == wo", wi, wi)
    # normal incidence: wi on the normal, wo anywhere above (and wo on the normal too)
    m = 128
    wo = _dir(np.arccos(rng.uniform(0.02, 1, m)), rng.uniform(0, 2 * np.pi, m))
    add("normal incidence", np.tile([0.0, 0.0, 1.0], (m, 1)), np.vstack([wo[:-1], [0.0, 0.0, 1.0]]))
    # h exactly on the normal (wo the mirror of wi about it): theta_h = 0, phi_h by convention 0
    wi = _dir(rng.uniform(0.01, 1.5, m), rng.uniform(0, 2 * np.pi, m)).astype(np.float32).astype(np.float64)
    add("mirror (theta_h = 0)", wi, wi * [-1.0, -1.0, 1.0])
    # grazing: one or both directions 1e-3 to 2e-2 rad above the horizon
    g = np.pi / 2 - 10.0 ** rng.uniform(-3, np.log10(0.02), m)
    other = _dir(np.arccos(rng.uniform(0.02, 1, m)), rng.uniform(0, 2 * np.pi, m))
    graze = _dir(g, rng.uniform(0, 2 * np.pi, m))
    add("grazing", np.vstack([graze, graze[: m // 2]]),
        np.vstack([other, _dir(np.pi / 2 - 10.0 ** rng.uniform(-3, -1.7, m // 2), rng.uniform(0, 2 * np.pi, m // 2))]))
    # below the horizon: f_r = 0 whatever the network says
    below = _dir(rng.uniform(np.pi / 2 + 1e-3, np.pi, m), rng.uniform(0, 2 * np.pi, m))
    add("below the horizon", np.vstack([below, other]), np.vstack([other, below]))
    return groups


def all_pairs(groups) -> tuple[np.ndarray, np.ndarray]:
    return (np.concatenate([g[0] for g in groups.values()]), np.concatenate([g[1] for g in groups.values()]))


def reference_eval(entry, wi, wo, network: str = "float32") -> np.ndarray:
    """The reference f_r (N, 3) of a mainNet entry at float32 directions: angles and output mapping
    in float64, features rounded to float32, the network in float32 (the spec's reference,
    ``mainnet_brdf``) or, with ``network="float64"``, in float64 (free of summation noise)."""
    th, td, pd = dirs_to_rusinkiewicz(np.asarray(wi, np.float64), np.asarray(wo, np.float64))
    if network == "float32":
        return mainnet_brdf(entry.stored_layers(), th, td, pd)
    h = mainnet_features(th, td, pd).astype(np.float64)
    for W, b in entry.stored_layers():
        h = np.maximum(h @ W.astype(np.float64) + b.astype(np.float64), 0.0)
    f = unmap_output(h)
    ci, co = cos_terms(th, td, pd)
    f[(ci <= 0) | (co <= 0)] = 0.0
    return f


def relative_error(got, ref, floor: float) -> np.ndarray:
    """|got - ref| / max(|ref|, floor) per value (an absolute error ``floor`` where f_r is tiny)."""
    got, ref = np.asarray(got, np.float64), np.asarray(ref, np.float64)
    return np.abs(got - ref) / np.maximum(np.abs(ref), floor)


# --- C ------------------------------------------------------------------------------------------

def c_compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")


_C_DRIVER = """\
#include <stdio.h>
#include <stdlib.h>
{decls}
int main(int argc, char **argv)
{{
    float wi[3], wo[3], f[3];
    int which = atoi(argv[1]);
    (void)argc;
    while (fread(wi, sizeof wi, 1, stdin) == 1 && fread(wo, sizeof wo, 1, stdin) == 1) {{
{calls}
        fwrite(f, sizeof f, 1, stdout);
    }}
    return 0;
}}
"""


class CProgram:
    """C files ``{stem: source}`` compiled with a driver: ``eval(k, wi, wo)`` runs ``prefixes[k]_eval``
    (by default one material per file, named by the file's stem)."""

    def __init__(self, sources: dict[str, str], workdir: str, prefixes=None, cc: str | None = None):
        self.prefixes = list(prefixes or sources)
        os.makedirs(workdir, exist_ok=True)
        files = []
        for stem, src in sources.items():
            path = os.path.join(workdir, f"{stem}.c")
            with open(path, "w") as f:
                f.write(src)
            files.append(path)
        decls = "".join(f"void {p}_eval(const float wi[3], const float wo[3], float out[3]);\n" for p in self.prefixes)
        calls = "\n".join(f"        {'if' if k == 0 else 'else if'} (which == {k}) {p}_eval(wi, wo, f);"
                          for k, p in enumerate(self.prefixes))
        driver = os.path.join(workdir, "driver.c")
        with open(driver, "w") as f:
            f.write(_C_DRIVER.format(decls=decls, calls=calls))
        self.exe = os.path.join(workdir, "eval")
        cmd = [cc or c_compiler(), *C_FLAGS, "-o", self.exe, driver, *files, "-lm"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stderr}")

    def eval(self, which: int, wi, wo) -> np.ndarray:
        pairs = np.concatenate([np.asarray(wi, np.float32), np.asarray(wo, np.float32)], axis=1)
        r = subprocess.run([self.exe, str(which)], input=np.ascontiguousarray(pairs).tobytes(),
                           capture_output=True, check=True)
        return np.frombuffer(r.stdout, dtype=np.float32).reshape(-1, 3)


def eval_c(sources: dict[str, str], wi, wo) -> list[np.ndarray]:
    """Compile ``{prefix: C source}`` into one program; f_r (N, 3) float32 of each material."""
    with tempfile.TemporaryDirectory(prefix="brdfz-c-") as d:
        prog = CProgram(sources, d)
        return [prog.eval(k, wi, wo) for k in range(len(sources))]


# --- GLSL in WebGL2 -----------------------------------------------------------------------------

_GLSL_PAGE_JS = """
({src, names, wi, wo, width, height}) => {
  const canvas = document.createElement('canvas');
  const gl = canvas.getContext('webgl2');
  if (!gl) return {error: 'no WebGL2'};
  if (!gl.getExtension('EXT_color_buffer_float')) return {error: 'no EXT_color_buffer_float'};
  const vs = `#version 300 es
void main() { vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
              gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0); }`;
  const calls = names.map((p, k) => `${k === 0 ? '' : 'else '}if (u_which == ${k}) f = ${p}_eval(wi, wo);`).join('\\n  ');
  const fs = `#version 300 es
precision highp float;
precision highp int;
precision highp sampler2D;
uniform sampler2D u_wi;
uniform sampler2D u_wo;
uniform int u_which;
out vec4 o_color;
${src}
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  vec3 wi = texelFetch(u_wi, p, 0).xyz, wo = texelFetch(u_wo, p, 0).xyz, f = vec3(-1.0);
  ${calls}
  o_color = vec4(f, 1.0);
}`;
  function compile(type, text) {
    const s = gl.createShader(type);
    gl.shaderSource(s, text);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error('compile: ' + gl.getShaderInfoLog(s));
    return s;
  }
  const prog = gl.createProgram();
  try {
    gl.attachShader(prog, compile(gl.VERTEX_SHADER, vs));
    gl.attachShader(prog, compile(gl.FRAGMENT_SHADER, fs));
  } catch (e) { return {error: String(e.message)}; }
  gl.linkProgram(prog);
  if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) return {error: 'link: ' + gl.getProgramInfoLog(prog)};
  gl.useProgram(prog);
  function texture(unit, values) {
    const t = gl.createTexture();
    gl.activeTexture(gl.TEXTURE0 + unit);
    gl.bindTexture(gl.TEXTURE_2D, t);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    const rgba = new Float32Array(width * height * 4);
    for (let i = 0; i < values.length / 3; ++i)
      for (let c = 0; c < 3; ++c) rgba[4 * i + c] = values[3 * i + c];
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA32F, width, height, 0, gl.RGBA, gl.FLOAT, rgba);
  }
  texture(0, wi);
  texture(1, wo);
  gl.uniform1i(gl.getUniformLocation(prog, 'u_wi'), 0);
  gl.uniform1i(gl.getUniformLocation(prog, 'u_wo'), 1);
  const target = gl.createTexture();
  gl.activeTexture(gl.TEXTURE2);
  gl.bindTexture(gl.TEXTURE_2D, target);
  gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA32F, width, height, 0, gl.RGBA, gl.FLOAT, null);
  const fb = gl.createFramebuffer();
  gl.bindFramebuffer(gl.FRAMEBUFFER, fb);
  gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, target, 0);
  if (gl.checkFramebufferStatus(gl.FRAMEBUFFER) !== gl.FRAMEBUFFER_COMPLETE) return {error: 'RGBA32F target incomplete'};
  gl.viewport(0, 0, width, height);
  const results = [];
  for (let k = 0; k < names.length; ++k) {
    gl.uniform1i(gl.getUniformLocation(prog, 'u_which'), k);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    const px = new Float32Array(width * height * 4);
    gl.readPixels(0, 0, width, height, gl.RGBA, gl.FLOAT, px);
    results.push(Array.from(px));
  }
  const err = gl.getError();
  return err ? {error: 'GL error ' + err} : {results};
}
"""

WEBGL_WIDTH = 64


class WebGLEvaluator:
    """One headless Chromium page that evaluates GLSL from ``glsl_source`` in WebGL2 (RGBA32F)."""

    def __init__(self):
        from playwright.sync_api import sync_playwright

        from ..edit.browser import CHROMIUM_ARGS, chromium_path

        self._pw = sync_playwright().start()
        try:
            self._browser = self._pw.chromium.launch(executable_path=chromium_path(), headless=True,
                                                     args=CHROMIUM_ARGS)
            self._page = self._browser.new_page()
        except BaseException:
            self._pw.stop()
            raise

    def close(self) -> None:
        try:
            self._browser.close()
        finally:
            self._pw.stop()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def unavailable(self) -> str | None:
        """Why this browser cannot run the check (no WebGL2, no float render target), or None."""
        why = self._page.evaluate("""() => { const gl = document.createElement('canvas').getContext('webgl2');
            if (!gl) return 'Chromium has no WebGL2 here';
            return gl.getExtension('EXT_color_buffer_float') ? null : 'WebGL2 lacks EXT_color_buffer_float'; }""")
        return why

    def eval(self, sources: dict[str, str], wi, wo) -> list[np.ndarray]:
        """Compile ``{prefix: GLSL}`` into one fragment shader; f_r (N, 3) float32 of each material.

        Raises RuntimeError with the compiler's log if the shader does not compile.
        """
        wi, wo = np.asarray(wi, np.float32), np.asarray(wo, np.float32)
        n = len(wi)
        width = min(WEBGL_WIDTH, n)
        height = -(-n // width)
        res = self._page.evaluate(_GLSL_PAGE_JS, {
            "src": "\n".join(sources.values()), "names": list(sources), "width": width, "height": height,
            "wi": wi.ravel().astype(np.float64).tolist(), "wo": wo.ravel().astype(np.float64).tolist()})
        if "error" in res:
            raise RuntimeError(f"WebGL2: {res['error']}")
        return [np.asarray(px, np.float32).reshape(-1, 4)[:n, :3] for px in res["results"]]


def webgl_unavailable() -> str | None:
    """Why the WebGL2 check cannot run at all (no playwright, no Chromium), or None."""
    from ..edit.browser import unavailable

    return unavailable()
