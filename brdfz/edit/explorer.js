"use strict";
// brdfz explorer: the library map, and every entry live: a WebGL2 sphere of the entry (a latent: its
// decoder's values on a feature grid, shipped in the page; a mainNet entry: its own network, on a
// grid computed on the GPU), the incidence-plane polar plot and the (theta_h, theta_d) slice, one
// entry or two.
// DATA (the JSON block) and the shader sources (script tags) are written by brdfz explore.

const DATA = JSON.parse(document.getElementById("data").textContent);
const E = DATA.entries;
const LIVE = DATA.live;
const MAP_SIZE = 560, PAD = 22, THUMB = 30;
const LUMA = [0.2126, 0.7152, 0.0722];
let selected = -1, target = -1, compare = -1;

function fmt(x, d) { return (x === null || x === undefined) ? "-" : (x === Infinity ? "inf" : Number(x).toFixed(d)); }
function $(id) { return document.getElementById(id); }

// --- what each entry is, on the CPU (plots) ------------------------------------------------------

function bytesOf(b64) {
  const bin = atob(b64), bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
  return bytes;
}

function halfToFloat(h) {
  const s = (h & 0x8000) ? -1 : 1, e = (h >> 10) & 0x1f, m = h & 0x3ff;
  if (e === 0) return s * m * Math.pow(2, -24);
  if (e === 31) return m ? NaN : s * Infinity;
  return s * (1 + m / 1024) * Math.pow(2, e - 15);
}

// a mainNet entry: its packed network; a latent: its decoded grid (float16 RGB, u fastest, then v,
// then w), which the texture gets as it is and the plots read as the texture unit does. A grid is
// decoded when first used: the first frame does not wait for the library's other 80 grids.
function decodeEntry(e) {
  if (e.net) {
    const P = new Float32Array(bytesOf(e.net).buffer), o = P.length - 8;
    return { kind: "net", P, groups: e.groups, post: Array.from(P.subarray(o, o + 4)),
             shift: Array.from(P.subarray(o + 4, o + 7)) };
  }
  if (e.grid) {
    let halves = null, table = null;
    return {
      kind: "grid", size: LIVE.decoded_grid, post: e.post, shift: [0, 0, 0],
      get halves() { if (!halves) halves = new Uint16Array(bytesOf(e.grid).buffer); return halves; },
      get table() {
        if (!table) {
          const h = this.halves;
          table = new Float64Array(h.length);
          for (let k = 0; k < h.length; k++) table[k] = halfToFloat(h[k]);
        }
        return table;
      },
    };
  }
  return null;
}
const NETS = E.map(decodeEntry);

function expm1(v) { return Math.expm1(v); }

// spec section 10's features from directions, the trig-free form (the shader's, in double here)
function features(wi, wo) {
  let hx = wi[0] + wo[0], hy = wi[1] + wo[1], hz = wi[2] + wo[2];
  const hn = Math.hypot(hx, hy, hz); hx /= hn; hy /= hn; hz /= hn;
  const r = Math.sqrt(hx * hx + hy * hy);
  const th = r > 0 ? Math.atan2(r, hz) : 0;
  const c = r > 0 ? hx / r : 1, s = r > 0 ? hy / r : 0;
  const tx = c * wi[0] + s * wi[1], ty = -s * wi[0] + c * wi[1], tz = wi[2];
  const dx = hz * tx - r * tz, dy = ty, dz = r * tx + hz * tz;
  const q = dx * dx + dy * dy;
  const td = (q === 0 && dz > 0) ? 0 : Math.atan2(Math.sqrt(q), dz);
  return [Math.sqrt(th / (Math.PI / 2)), td / (Math.PI / 2), q > 0 ? 2 * dx * dy / q : 0,
          q > 0 ? (dx * dx - dy * dy) / q : 1];
}

function featuresOfAngles(th, td, pd) {
  return [Math.sqrt(Math.max(th, 0) / (Math.PI / 2)), td / (Math.PI / 2), Math.sin(2 * pd), Math.cos(2 * pd)];
}

// the decoded grid at features x, trilinear as the sphere's texture unit reads it (viewer.py's
// grid_lookup): node i of NU at texel centre i, clamped in u and v, phi_d periodic
function gridMapped(view, x) {
  const [NU, NV, NW] = view.size, T = view.table;
  const fu = x[0] * (NU - 1), fv = x[1] * (NV - 1);
  let w = Math.atan2(x[2], x[3]) / (2 * Math.PI);
  if (w < 0) w += 1;
  const fw = w * NW;
  const i0 = Math.min(Math.max(Math.floor(fu), 0), NU - 2), j0 = Math.min(Math.max(Math.floor(fv), 0), NV - 2);
  const a = Math.min(Math.max(fu - i0, 0), 1), b = Math.min(Math.max(fv - j0, 0), 1);
  const kf = Math.floor(fw), c = fw - kf, k0 = ((kf % NW) + NW) % NW, k1 = (k0 + 1) % NW;
  const y = [0, 0, 0];
  for (const [di, wa] of [[0, 1 - a], [1, a]]) for (const [dj, wb] of [[0, 1 - b], [1, b]])
    for (const [k, wc] of [[k0, 1 - c], [k1, c]]) {
      const o = 3 * ((k * NV + j0 + dj) * NU + i0 + di), wt = wa * wb * wc;
      y[0] += wt * T[o]; y[1] += wt * T[o + 1]; y[2] += wt * T[o + 2];
    }
  return y;
}

// spec section 10's output mapping, then the entry's mean-cos form and gain (post: gain rgb, flag)
function postStep(y, view, ci, co) {
  const out = [0, 0, 0];
  for (let c = 0; c < 3; c++) {
    let v = 0.15 * (y[c] + view.shift[c]);
    for (let k = 0; k < 4; k++) v = expm1(v);
    if (view.post[3] > 0.5) v /= Math.max(0.5 * (ci + co), 1e-3);
    out[c] = v * view.post[c];
  }
  return out;
}

// an entry's f_r at features x with cos theta_i, cos theta_o
function evalEntry(view, x, ci, co) {
  if (ci <= 0 || co <= 0) return [0, 0, 0];
  return postStep(view.kind === "grid" ? gridMapped(view, x) : packedMapped(view, x), view, ci, co);
}

// the packed network (viewer.py's layout) on features x: its mapped output
function packedMapped(net, x) {
  const P = net.P, G = net.groups;
  let a = new Float64Array(4 * G[0]);
  a.set(x);
  let off = 0;
  for (let l = 0; l + 1 < G.length; l++) {
    const gi = G[l], go = G[l + 1], b = new Float64Array(4 * go);
    for (let g = 0; g < go; g++) {
      const acc = [P[4 * off], P[4 * off + 1], P[4 * off + 2], P[4 * off + 3]];
      off += 1;
      for (let k = 0; k < gi; k++) {
        for (let m = 0; m < 4; m++) {
          const v = a[4 * k + m], base = 4 * (off + m);
          acc[0] += P[base] * v; acc[1] += P[base + 1] * v; acc[2] += P[base + 2] * v; acc[3] += P[base + 3] * v;
        }
        off += 4;
      }
      for (let m = 0; m < 4; m++) b[4 * g + m] = Math.max(acc[m], 0);
    }
    a = b;
  }
  return [a[0], a[1], a[2]];
}

function frDirs(view, wi, wo) { return evalEntry(view, features(wi, wo), wi[2], wo[2]); }

function frAngles(view, th, td, pd) {
  const a = Math.cos(th) * Math.cos(td), b = Math.sin(th) * Math.sin(td) * Math.cos(pd);
  return evalEntry(view, featuresOfAngles(th, td, pd), a - b, a + b);
}

function lum(f) { return LUMA[0] * f[0] + LUMA[1] * f[1] + LUMA[2] * f[2]; }

// --- the live view (WebGL2) ----------------------------------------------------------------------

const live = {
  gl: null, error: null, yaw: 0, pitch: 0, mode: "environment", view: 0, stops: 0,
  frames: 0, settled: 0, log: [], marks: {}, afterFrame: [], scriptStartMs: performance.now(), firstFrameMs: null, lastFrameMs: null, rotation: null, drawn: null, scale: 1,
};
window.brdfzLive = live;

function shaderSource(id, defines) {
  const src = document.getElementById(id).textContent.trim();
  const nl = src.indexOf("\n");
  return src.slice(0, nl + 1) + defines + src.slice(nl + 1);
}

function compile(gl, type, src) {
  const s = gl.createShader(type);
  gl.shaderSource(s, src); gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error("shader: " + gl.getShaderInfoLog(s));
  return s;
}

function program(gl, vs, fs) {
  const p = gl.createProgram();
  gl.attachShader(p, compile(gl, gl.VERTEX_SHADER, vs));
  gl.attachShader(p, compile(gl, gl.FRAGMENT_SHADER, fs));
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error("link: " + gl.getProgramInfoLog(p));
  return p;
}

function initLive() {
  const canvas = $("live");
  const R = LIVE.resolution;
  canvas.width = R; canvas.height = R;
  const gl = canvas.getContext("webgl2", { antialias: false, preserveDrawingBuffer: true });
  live.marks.context = performance.now();  // the browser's WebGL start-up, before any of the page's work
  if (!gl) { live.error = "this browser has no WebGL2: no live view"; return; }
  if (!gl.getExtension("EXT_color_buffer_float")) { live.error = "no float render targets (EXT_color_buffer_float): no live view"; return; }
  // float32 grids need the linear-filtering extension; half floats always filter
  const f32 = !!gl.getExtension("OES_texture_float_linear");
  const maxVec4 = Math.floor(gl.getParameter(gl.MAX_UNIFORM_BLOCK_SIZE) / 16);
  NETS.forEach((n, i) => { if (n && n.kind === "net" && (n.P.length / 4 > maxVec4 || n.groups.length > 9 || Math.max(...n.groups) > 16)) NETS[i] = null; });
  const np = Math.max(1, ...NETS.map(n => n && n.kind === "net" ? n.P.length / 4 : 0));
  const maxl = Math.max(1, LIVE.environment.directions.length, LIVE.quick.directions.length, LIVE.point.directions.length);
  const vs = $("quad-vert").textContent.trim();
  // the network grid's shader is compiled when a mainNet entry is first shown: a latent's first
  // frame does not wait for it
  live.tableSource = [vs, shaderSource("table-frag", `#define NP ${np}\n`)];
  live.prog = program(gl, vs, shaderSource("live-frag", `#define MAXL ${maxl}\n`));
  live.tone = program(gl, vs, $("tonemap-frag").textContent.trim());
  live.marks.shaders = performance.now();
  live.np = np;
  live.ubo = gl.createBuffer();
  gl.bindBuffer(gl.UNIFORM_BUFFER, live.ubo);
  gl.bufferData(gl.UNIFORM_BUFFER, np * 16, gl.DYNAMIC_DRAW);
  live.grids = [0, 1].map(() => {
    const t = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_3D, t);
    gl.texParameteri(gl.TEXTURE_3D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_3D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_3D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_3D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_3D, gl.TEXTURE_WRAP_R, gl.REPEAT);  // phi_d is periodic
    return t;
  });
  live.f32 = f32;
  live.gridFormat = f32 ? "RGBA32F" : "RGBA16F";
  live.gridOf = [-1, -1];
  live.gridSize = [LIVE.grid, LIVE.grid];
  live.gridMs = [];
  live.gridFbo = gl.createFramebuffer();
  const target = () => {
    const tex = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, tex);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA32F, R, R, 0, gl.RGBA, gl.FLOAT, null);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    const fbo = gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, tex, 0);
    return [tex, fbo, gl.checkFramebufferStatus(gl.FRAMEBUFFER) === gl.FRAMEBUFFER_COMPLETE];
  };
  let ok1, ok2;
  [live.tex, live.fbo, ok1] = target();
  [live.fineTex, live.fineFbo, ok2] = target();
  if (!ok1 || !ok2) { live.error = "float target incomplete: no live view"; return; }
  live.blend = !!gl.getExtension("EXT_float_blend");  // adding the fine set's batches up
  live.maxl = maxl;
  gl.bindFramebuffer(gl.FRAMEBUFFER, null);
  live.vao = gl.createVertexArray();
  live.gl = gl;
  canvas.addEventListener("pointerdown", ev => {
    canvas.setPointerCapture(ev.pointerId);
    live.drag = [ev.clientX, ev.clientY];
  });
  canvas.addEventListener("pointermove", ev => {
    if (!live.drag) return;
    live.yaw += (ev.clientX - live.drag[0]) * 0.01;
    live.pitch = Math.max(-Math.PI / 2, Math.min(Math.PI / 2, live.pitch + (ev.clientY - live.drag[1]) * 0.01));
    live.drag = [ev.clientX, ev.clientY];
    requestLive();
  });
  const stop = () => { if (live.drag) { live.drag = null; requestLive(false); } };
  canvas.addEventListener("pointerup", stop);
  canvas.addEventListener("pointercancel", stop);
}

// entry i's feature grid into grid texture ``slot`` (once per entry and slot): a latent's decoded
// grid as it is in the page; a mainNet entry's network evaluated on the GPU
function ensureGrid(slot, i) {
  if (live.gridOf[slot] === i) return;
  const gl = live.gl, t0 = performance.now();
  if (NETS[i].kind === "grid") {
    const [NU, NV, NW] = NETS[i].size;
    gl.bindTexture(gl.TEXTURE_3D, live.grids[slot]);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    gl.texImage3D(gl.TEXTURE_3D, 0, gl.RGB16F, NU, NV, NW, 0, gl.RGB, gl.HALF_FLOAT, NETS[i].halves);
    live.gridOf[slot] = i;
    live.gridSize[slot] = NETS[i].size;
    live.gridMs.push(performance.now() - t0);
    return;
  }
  const [NU, NV, NW] = LIVE.grid, f32 = live.f32;
  gl.bindTexture(gl.TEXTURE_3D, live.grids[slot]);
  gl.texImage3D(gl.TEXTURE_3D, 0, f32 ? gl.RGBA32F : gl.RGBA16F, NU, NV, NW, 0, gl.RGBA, f32 ? gl.FLOAT : gl.HALF_FLOAT, null);
  if (!live.table) {
    live.table = program(gl, ...live.tableSource);
    gl.uniformBlockBinding(live.table, gl.getUniformBlockIndex(live.table, "Net"), 0);
  }
  const buf = new Float32Array(live.np * 4);
  buf.set(NETS[i].P);
  gl.bindBuffer(gl.UNIFORM_BUFFER, live.ubo);
  gl.bufferSubData(gl.UNIFORM_BUFFER, 0, buf);
  gl.bindBufferBase(gl.UNIFORM_BUFFER, 0, live.ubo);
  gl.useProgram(live.table);
  const u = name => gl.getUniformLocation(live.table, name);
  const groups = new Int32Array(9);
  NETS[i].groups.forEach((g, k) => { groups[k] = g; });
  gl.uniform1iv(u("uGroups"), groups);
  gl.uniform1i(u("uLayers"), NETS[i].groups.length - 1);
  gl.uniform3f(u("uSize"), NU, NV, NW);
  gl.bindVertexArray(live.vao);
  gl.bindFramebuffer(gl.FRAMEBUFFER, live.gridFbo);
  gl.viewport(0, 0, NU, NV);
  for (let k = 0; k < NW; k++) {
    gl.framebufferTextureLayer(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, live.grids[slot], 0, k);
    gl.uniform1i(u("uLayer"), k);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
  }
  gl.bindFramebuffer(gl.FRAMEBUFFER, null);
  live.gridOf[slot] = i;
  live.gridSize[slot] = LIVE.grid;
  live.gridMs.push(performance.now() - t0);
}

// R = R_y'(pitch) R_z(yaw): viewer.py's rotation(); rows
function rotationRows(yaw, pitch) {
  const cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
  const rz = [[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]], ry = [[cp, 0, -sp], [0, 1, 0], [sp, 0, cp]];
  return ry.map(row => [0, 1, 2].map(j => row[0] * rz[0][j] + row[1] * rz[1][j] + row[2] * rz[2][j]));
}

// A quick frame first (half the pixels per side, the median cut one level coarser: each of its
// lights is the sum of 4 of the full set's), the full frame on the next animation frame, so a
// selection or a drag shows at once and settles to the full render
// A quick frame first (half the pixels per side, the median cut one level coarser: each of its
// lights is the sum of 4 of the full set's), then the full frame, then, where float blending is
// there, the fine set (8 times the lights: a glossy highlight is no longer a few dots) added up
// in batches on the following animation frames; any change starts again. The plots wait for
// the quick frame: the sphere shows first.
let livePending = false, liveQuick = false, plotsPending = false;
function requestLive(quick) {
  if (!live.gl) return;
  liveQuick = quick === undefined ? true : quick;
  live.fineJob = null;
  if (livePending) return;
  livePending = true;
  requestAnimationFrame(() => {
    livePending = false;
    drawLive(liveQuick);
    for (const f of live.afterFrame.splice(0)) setTimeout(f, 0);
    if (plotsPending) setTimeout(drawPlots, 0);
    if (liveQuick && !live.drag) requestLive(false);
    else if (!liveQuick) startFine();
  });
}

function drawPlots() {
  if (!plotsPending) return;
  plotsPending = false;
  drawPolar(); drawSlice();
  live.marks.plots = performance.now();
}

function postOf(i) { return NETS[i].post; }

function liveEntries() {
  const view = compare >= 0 ? live.view : 0;
  return [view, selected, compare >= 0 ? compare : selected];
}

// one pass of the sphere shader into ``fbo`` at R x R with lights [first, first + count) of ``lights``
function spherePass(fbo, R, lights, first, count) {
  const gl = live.gl, [view, a, b] = liveEntries(), P = live.prog;
  gl.useProgram(P);
  gl.bindVertexArray(live.vao);
  gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
  gl.viewport(0, 0, R, R);
  const u = name => gl.getUniformLocation(P, name);
  gl.activeTexture(gl.TEXTURE0); gl.bindTexture(gl.TEXTURE_3D, live.grids[0]);
  gl.activeTexture(gl.TEXTURE1); gl.bindTexture(gl.TEXTURE_3D, live.grids[1]);
  gl.uniform1i(u("uTableA"), 0);
  gl.uniform1i(u("uTableB"), 1);
  gl.uniform4fv(u("uPostA"), postOf(a));
  gl.uniform4fv(u("uPostB"), postOf(b));
  gl.uniform3fv(u("uSizeA"), live.gridSize[0]);
  gl.uniform3fv(u("uSizeB"), live.gridSize[view > 0 ? 1 : 0]);
  gl.uniform1i(u("uView"), view);
  gl.uniform1i(u("uNumLights"), count);
  const dirs = new Float32Array(4 * live.maxl), irr = new Float32Array(4 * live.maxl);
  for (let i = 0; i < count; i++) { dirs.set(lights.directions[first + i], 4 * i); irr.set(lights.irradiance[first + i], 4 * i); }
  gl.uniform4fv(u("uDir"), dirs);
  gl.uniform4fv(u("uIrr"), irr);
  // uniformMatrix3fv takes columns: the transpose of the rows
  gl.uniformMatrix3fv(u("uRot"), false, [0, 1, 2].flatMap(j => live.rotation.map(r => r[j])));
  gl.uniform1f(u("uRes"), R);
  gl.drawArrays(gl.TRIANGLES, 0, 3);
}

function finish(t0, set, n, R, quick) {
  const gl = live.gl, [view, a, b] = liveEntries();
  toneLive();
  const px = new Uint8Array(4);
  gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);  // waits for the frame
  const ms = performance.now() - t0;
  live.frames += 1;
  live.lastFrameMs = ms;
  if (live.firstFrameMs === null) live.firstFrameMs = performance.now();
  live.drawn = { a: E[a].name, b: E[b].name, view, mode: live.mode, lights: set, n_lights: n,
                 resolution: R, quick: !!quick, yaw: live.yaw, pitch: live.pitch, ms };
  live.log.push({ entry: E[a].name, lights: set, quick: !!quick, ms: Math.round(ms * 10) / 10, grids: live.gridMs.length });
  const grid = NETS[a].kind === "grid" ? `${NETS[a].size.join("x")} RGB16F (decoded)` : `${LIVE.grid.join("x")} ${live.gridFormat} (its network)`;
  $("livenote").textContent = `last frame ${ms.toFixed(0)} ms: ${n} light${n > 1 ? "s" : ""}, ` +
    `${R}x${R} pixels${quick ? " (quick frame)" : ""}; grid ${grid}`;
}

function drawLive(quick) {
  const gl = live.gl;
  if (!gl || selected < 0) return;
  const [view, a, b] = liveEntries();
  if (!NETS[a] || !NETS[b]) { $("livenote").textContent = "no live view for this entry (network too large for the page's shader)"; return; }
  const t0 = performance.now();
  ensureGrid(0, a);
  if (view > 0) ensureGrid(1, b);
  const set = live.mode === "point" ? "point" : (quick ? "quick" : "environment");
  const lights = LIVE[set];
  live.rotation = rotationRows(live.yaw, live.pitch);
  const R = quick ? LIVE.resolution / 2 : LIVE.resolution;
  gl.disable(gl.BLEND);
  spherePass(live.fbo, R, lights, 0, lights.directions.length);
  live.shown = "main";
  live.scale = R / LIVE.resolution;
  finish(t0, set, lights.directions.length, R, quick);
  if (!quick && !fineApplies()) live.settled += 1;
}

function fineApplies() {
  return live.blend && LIVE.fine && live.mode !== "point" && liveEntries()[0] !== 3 && !live.drag;
}

function startFine() {
  if (!fineApplies()) return;
  const job = { k: 0, t0: performance.now() };
  live.fineJob = job;
  const step = () => {
    if (live.fineJob !== job) return;
    const gl = live.gl, lights = LIVE.fine, n = lights.directions.length, batch = live.maxl;
    if (job.k === 0) gl.disable(gl.BLEND);
    else {
      gl.enable(gl.BLEND);
      gl.blendEquation(gl.FUNC_ADD);
      gl.blendFuncSeparate(gl.ONE, gl.ONE, gl.ZERO, gl.ONE);  // radiance adds up, coverage stays 1
    }
    spherePass(live.fineFbo, LIVE.resolution, lights, job.k, Math.min(batch, n - job.k));
    gl.disable(gl.BLEND);
    job.k += batch;
    if (job.k < n) { requestAnimationFrame(step); return; }
    live.fineJob = null;
    live.shown = "fine";
    live.scale = 1;
    finish(job.t0, "fine", n, LIVE.resolution, false);
    live.settled += 1;
  };
  requestAnimationFrame(step);
}

function toneLive() {
  const gl = live.gl;
  gl.bindFramebuffer(gl.FRAMEBUFFER, null);
  gl.viewport(0, 0, LIVE.resolution, LIVE.resolution);
  gl.useProgram(live.tone);
  gl.activeTexture(gl.TEXTURE0);
  gl.bindTexture(gl.TEXTURE_2D, live.shown === "fine" ? live.fineTex : live.tex);
  gl.uniform1i(gl.getUniformLocation(live.tone, "uLinear"), 0);
  gl.uniform1f(gl.getUniformLocation(live.tone, "uExposure"), exposure());
  gl.uniform1f(gl.getUniformLocation(live.tone, "uScale"), live.scale);
  gl.drawArrays(gl.TRIANGLES, 0, 3);
}

function exposure() {
  const base = live.mode === "point" ? LIVE.point_exposure : LIVE.exposure;
  return base * Math.pow(2, live.stops);
}

// the float target as base64 little-endian float32 RGBA, rows bottom-up (the test reads it)
live.readLinear = function () {
  const gl = live.gl, R = live.drawn.resolution;
  gl.bindFramebuffer(gl.FRAMEBUFFER, live.shown === "fine" ? live.fineFbo : live.fbo);
  const out = new Float32Array(R * R * 4);
  gl.readPixels(0, 0, R, R, gl.RGBA, gl.FLOAT, out);
  gl.bindFramebuffer(gl.FRAMEBUFFER, null);
  const bytes = new Uint8Array(out.buffer);
  let s = "";
  for (let i = 0; i < bytes.length; i += 0x8000) s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
  return btoa(s);
};

// --- the plots -----------------------------------------------------------------------------------

const plots = { polar: null, slice: null };
window.brdfzPlots = plots;
const THETA_O = Array.from({ length: 181 }, (_, k) => k - 90);

function plotEntries() {
  const out = [];
  if (selected >= 0 && NETS[selected]) out.push(selected);
  if (compare >= 0 && compare !== selected && NETS[compare]) out.push(compare);
  return out;
}

function drawPolar() {
  const ti = Number($("thetai").value);
  const logScale = $("polarlog").checked;
  $("thetailabel").textContent = `theta_i = ${ti}\u00b0`;
  const rad = ti * Math.PI / 180;
  const wi = [-Math.sin(rad), 0, Math.cos(rad)];
  const series = plotEntries().map(i => ({
    name: E[i].name,
    fr: THETA_O.map(t => { const r = t * Math.PI / 180; return frDirs(NETS[i], wi, [Math.sin(r), 0, Math.cos(r)]); }),
  }));
  plots.polar = { theta_i_deg: ti, theta_o_deg: THETA_O, log: logScale, series };
  const cv = $("polar"), ctx = cv.getContext("2d"), W = cv.width, H = cv.height;
  const cx = W / 2, cy = H - 18, R = Math.min(W / 2 - 10, H - 30);
  ctx.fillStyle = "#0e0f12"; ctx.fillRect(0, 0, W, H);
  let fmax = 0;
  series.forEach(s => s.fr.forEach(f => { fmax = Math.max(fmax, lum(f)); }));
  const DEC = 4;
  const radius = v => {
    if (!(v > 0) || !(fmax > 0)) return 0;
    if (!logScale) return R * v / fmax;
    return R * Math.max(0, Math.log10(v / fmax) + DEC) / DEC;
  };
  ctx.strokeStyle = "#333"; ctx.fillStyle = "#778"; ctx.font = "10px system-ui";
  for (let k = 1; k <= 4; k++) {
    ctx.beginPath(); ctx.arc(cx, cy, R * k / 4, Math.PI, 2 * Math.PI); ctx.stroke();
    const lab = logScale ? `${fmt(fmax * Math.pow(10, k - DEC), 2)}` : fmt(fmax * k / 4, 2);
    ctx.fillText(lab, cx + R * k / 4 - 14, cy + 12);
  }
  for (let a = -90; a <= 90; a += 30) {
    const r = a * Math.PI / 180;
    ctx.beginPath(); ctx.moveTo(cx, cy); ctx.lineTo(cx + R * Math.sin(r), cy - R * Math.cos(r)); ctx.stroke();
  }
  // the light's direction
  ctx.strokeStyle = "#fc6"; ctx.setLineDash([2, 3]);
  ctx.beginPath(); ctx.moveTo(cx, cy); ctx.lineTo(cx - R * Math.sin(rad), cy - R * Math.cos(rad)); ctx.stroke();
  ctx.setLineDash([]);
  const colours = ["#6cf", "#f8a"];
  series.forEach((s, si) => {
    ctx.strokeStyle = colours[si]; ctx.lineWidth = 2; ctx.setLineDash(si ? [6, 3] : []);
    ctx.beginPath();
    THETA_O.forEach((t, k) => {
      const r = t * Math.PI / 180, q = radius(lum(s.fr[k]));
      const x = cx + q * Math.sin(r), y = cy - q * Math.cos(r);
      if (k === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y);
    });
    ctx.stroke(); ctx.setLineDash([]); ctx.lineWidth = 1;
  });
  $("polarlegend").innerHTML = series.map((s, si) =>
    `<span style="color:${colours[si]}">${si ? "- - " : "\u2014 "}</span><span class="pname"></span>`).join(" &nbsp; ");
  $("polarlegend").querySelectorAll(".pname").forEach((el, k) => { el.textContent = series[k].name; });
  $("polarmax").textContent = fmax > 0 ? `peak luminance f_r ${fmax.toPrecision(3)} /sr` : "";
}

const SLICE_N = 90;
function sliceValues(net, pdDeg) {
  const out = new Float32Array(SLICE_N * SLICE_N * 3), pd = pdDeg * Math.PI / 180;
  for (let j = 0; j < SLICE_N; j++) {
    const td = (j + 0.5) / SLICE_N * Math.PI / 2;
    for (let i = 0; i < SLICE_N; i++) {
      const th = (i + 0.5) / SLICE_N * Math.PI / 2;
      out.set(frAngles(net, th, td, pd), 3 * (j * SLICE_N + i));
    }
  }
  return out;
}

function sliceImage(canvas, fn) {
  const ctx = canvas.getContext("2d"), img = ctx.createImageData(SLICE_N, SLICE_N);
  for (let j = 0; j < SLICE_N; j++) for (let i = 0; i < SLICE_N; i++) {
    const c = fn(j * SLICE_N + i), o = 4 * ((SLICE_N - 1 - j) * SLICE_N + i);  // theta_d up
    img.data[o] = c[0]; img.data[o + 1] = c[1]; img.data[o + 2] = c[2]; img.data[o + 3] = 255;
  }
  ctx.putImageData(img, 0, 0);
}

function srgb8(x) {
  x = Math.min(1, Math.max(0, x));
  return Math.round(255 * (x <= 0.0031308 ? 12.92 * x : 1.055 * Math.pow(x, 1 / 2.4) - 0.055));
}

function drawSlice() {
  const pd = Number($("phid").value);
  $("phidlabel").textContent = `phi_d = ${pd}\u00b0`;
  const ids = plotEntries();
  const series = ids.map(i => ({ name: E[i].name, fr: sliceValues(NETS[i], pd) }));
  plots.slice = { phi_d_deg: pd, n: SLICE_N, series: series.map(s => ({ name: s.name, fr: Array.from(s.fr) })) };
  // one exposure for both: the first entry's median luminance above the horizon maps to 0.3
  const L0 = [];
  if (series.length) for (let k = 0; k < SLICE_N * SLICE_N; k++) {
    const l = lum(series[0].fr.subarray(3 * k, 3 * k + 3)); if (l > 0) L0.push(l);
  }
  L0.sort((x, y) => x - y);
  const k = L0.length ? 0.3 / L0[Math.floor(L0.length / 2)] : 1;
  const tone = fr => p => [0, 1, 2].map(c => { const x = Math.max(0, fr[3 * p + c] * k); return srgb8(x / (1 + x) * 1.6); });
  const cvs = [$("sliceA"), $("sliceB"), $("sliceD")];
  cvs.forEach(c => { c.width = SLICE_N; c.height = SLICE_N; });
  $("sliceBbox").style.display = series.length > 1 ? "" : "none";
  $("sliceDbox").style.display = series.length > 1 ? "" : "none";
  if (series[0]) sliceImage(cvs[0], tone(series[0].fr));
  $("sliceAname").textContent = series[0] ? series[0].name : "";
  if (series.length > 1) {
    sliceImage(cvs[1], tone(series[1].fr));
    $("sliceBname").textContent = series[1].name;
    // log2 of B / A in luminance: blue where B is darker, red where brighter, +-2 stops full
    sliceImage(cvs[2], p => {
      const a = lum(series[0].fr.subarray(3 * p, 3 * p + 3)), b = lum(series[1].fr.subarray(3 * p, 3 * p + 3));
      if (!(a > 0) || !(b > 0)) return [60, 60, 60];
      const t = Math.max(-1, Math.min(1, Math.log2(b / a) / 2));
      return t > 0 ? [255, Math.round(255 * (1 - t)), Math.round(255 * (1 - t))]
                   : [Math.round(255 * (1 + t)), Math.round(255 * (1 + t)), 255];
    });
  }
}

function redrawAll() {
  plotsPending = true;
  if (live.gl && selected >= 0 && NETS[selected]) requestLive(); else drawPlots();
}

// --- the map, the neighbours, the blend ----------------------------------------------------------

function energyColour(a) {
  if (a > 1) return "rgb(255,60,40)";
  const stops = [[40, 30, 110], [30, 120, 160], [60, 180, 110], [250, 220, 60]];
  const p = Math.max(0, Math.min(1, a)) * (stops.length - 1);
  const i = Math.min(stops.length - 2, Math.floor(p)), f = p - i;
  const c = stops[i].map((v, k) => Math.round(v + f * (stops[i + 1][k] - v)));
  return `rgb(${c[0]},${c[1]},${c[2]})`;
}

function entryNode(ns, e, i, px, py) {
  const g = document.createElementNS(ns, "g");
  g.setAttribute("class", "entry");
  g.setAttribute("data-index", i);
  g.setAttribute("data-name", e.name);
  g.setAttribute("data-testid", "entry");
  g.setAttribute("transform", `translate(${px.toFixed(1)},${py.toFixed(1)})`);
  const r = document.createElementNS(ns, "rect");
  r.setAttribute("x", -2); r.setAttribute("y", -2);
  r.setAttribute("width", THUMB + 4); r.setAttribute("height", THUMB + 4);
  r.setAttribute("stroke", energyColour(e.albedo_max));
  const im = document.createElementNS(ns, "image");
  im.setAttribute("href", e.thumb); im.setAttribute("width", THUMB); im.setAttribute("height", THUMB);
  const t = document.createElementNS(ns, "title");
  t.textContent = `${e.name}  (${e.kind}; max albedo ${fmt(e.albedo_max, 3)})`;
  g.append(r, im, t);
  g.addEventListener("click", () => select(i));
  return g;
}

function drawMap() {
  const ns = "http://www.w3.org/2000/svg";
  const svg = $("mapsvg");
  const onMap = E.map((e, i) => i).filter(i => E[i].kind === "latent");
  if (onMap.length) {
    const xs = onMap.map(i => E[i].x), ys = onMap.map(i => E[i].y);
    const x0 = Math.min(...xs), x1 = Math.max(...xs), y0 = Math.min(...ys), y1 = Math.max(...ys);
    const span = Math.max(x1 - x0, y1 - y0) || 1;
    const inner = MAP_SIZE - 2 * PAD - THUMB, scale = inner / span;
    onMap.forEach(i => {
      const e = E[i];
      const px = PAD + (e.x - x0) * scale + (inner - (x1 - x0) * scale) / 2;
      const py = PAD + (y1 - e.y) * scale + (inner - (y1 - y0) * scale) / 2;
      svg.appendChild(entryNode(ns, e, i, px, py));
    });
  } else {
    svg.setAttribute("height", 0);
  }
  const others = E.map((e, i) => i).filter(i => E[i].kind !== "latent");
  const strip = $("stripsvg");
  const per = Math.floor((MAP_SIZE - 8) / (THUMB + 8));
  strip.setAttribute("height", others.length ? Math.ceil(others.length / per) * (THUMB + 8) + 4 : 0);
  others.forEach((i, k) => strip.appendChild(entryNode(ns, E[i], i, 6 + (k % per) * (THUMB + 8), 4 + Math.floor(k / per) * (THUMB + 8))));
  $("striplabel").style.display = others.length ? "" : "none";
  const bar = $("legendbar").getContext("2d");
  for (let k = 0; k < 200; k++) { bar.fillStyle = energyColour(k / 199); bar.fillRect(k, 0, 1, 10); }
  markMap();
}

// the entry pickers: a crowded map hides spheres under others
function fillPickers() {
  for (const sel of [$("compare"), $("open")]) {
    E.forEach((e, i) => { const o = document.createElement("option"); o.value = i; o.textContent = e.name; sel.appendChild(o); });
  }
}

function markMap() {
  const e = selected >= 0 ? E[selected] : null;
  document.querySelectorAll(".entry").forEach(g => {
    const k = Number(g.getAttribute("data-index"));
    g.classList.toggle("selected", k === selected);
    g.classList.toggle("neighbour", !!e && e.neighbours.some(n => n.index === k));
    g.classList.toggle("compared", k === compare);
  });
}

function pairSteps(a, b) {
  const key = a < b ? `${a}-${b}` : `${b}-${a}`;
  const s = DATA.interpolations[key];
  if (!s) return null;
  return a < b ? s : s.slice().reverse();
}

function select(i) {
  selected = i; target = -1;
  const e = E[i];
  markMap();
  $("selected-name").textContent = e.name;
  $("open").value = String(i);
  const warn = e.albedo_max > 1 ? ' <span class="warn">(&gt; 1: reflects more than it receives)</span>' : "";
  const fid = e.live_psnr_db === undefined ? "" :
    `<br>decoded grid vs the decoder per pixel: <b>${fmt(e.live_psnr_db, 1)} dB</b>` +
    (e.live_psnr_db < 30 ? ' <span class="warn">(visibly different: the map\'s thumbnail is the decoded entry)</span>' : "") +
    ` <span class="help" title="The live view and the plots read this latent's decoder values on a ${LIVE.decoded_grid.join("x")} grid of the features (sqrt(theta_h / 90\u00b0), theta_d / 90\u00b0, phi_d / 180\u00b0), interpolated trilinearly. This is the PSNR of the thumbnail sphere rendered from that grid against the same sphere with the decoder evaluated at every point (what brdfz decode gives): ${DATA.render.resolution}x${DATA.render.resolution}, ${DATA.render.lights} median-cut lights of the ${DATA.render.envmap} environment, linear HDR, peak = the decoder image's maximum.">?</span>`;
  $("selected-info").innerHTML = `${e.kind} entry; shown by ${e.net_source}${fid}<br>
    max directional albedo ${fmt(e.albedo_max, 3)}${warn}, mean (luminance) ${fmt(e.albedo_mean, 3)}` +
    (e.kind === "latent" ? `<br>map position (PCA) (${fmt(e.x, 3)}, ${fmt(e.y, 3)})` : "");
  $("neighbour-title").textContent = e.kind === "latent" ? "Nearest in latent space" : "Most alike (rendering PSNR)";
  const ol = $("neighbours");
  ol.innerHTML = "";
  e.neighbours.forEach(n => {
    const li = document.createElement("li");
    li.setAttribute("data-testid", "neighbour");
    li.setAttribute("data-name", E[n.index].name);
    li.setAttribute("data-index", n.index);
    const t = document.createElement("img"); t.src = E[n.index].thumb;
    const label = document.createElement("span");
    const dist = n.distance === null ? "" : `latent distance ${fmt(n.distance, 3)}, `;
    label.innerHTML = `<span class="nname"></span><br><span class="muted">${dist}spheres alike to <b>${fmt(n.psnr_db, 1)} dB</b>${pairSteps(i, n.index) ? "" : " (no blend steps)"}</span>`;
    label.querySelector(".nname").textContent = E[n.index].name;
    const go = document.createElement("button"); go.textContent = "open";
    go.addEventListener("click", ev => { ev.stopPropagation(); select(n.index); });
    li.append(t, label, go);
    li.addEventListener("click", () => { setTarget(n.index); setCompare(n.index); });
    ol.appendChild(li);
  });
  const first = e.neighbours.find(n => pairSteps(i, n.index));
  setTarget(first ? first.index : -1);
  setCompare(first ? first.index : (e.neighbours.length ? e.neighbours[0].index : -1));
}

function setCompare(j) {
  compare = j === selected ? -1 : j;
  $("compare").value = String(compare);
  document.querySelectorAll(".entry").forEach(g => g.classList.toggle("compared", Number(g.getAttribute("data-index")) === compare));
  redrawAll();
}

function setTarget(j) {
  target = j;
  document.querySelectorAll("#neighbours li").forEach(li =>
    li.classList.toggle("target", Number(li.getAttribute("data-index")) === j));
  const slider = $("slider");
  const steps = j >= 0 ? pairSteps(selected, j) : null;
  const label = $("blendlabel");
  if (!steps) {
    slider.disabled = true; slider.value = 0;
    label.textContent = j >= 0 ? `No precomputed blend between ${E[selected].name} and ${E[j].name}.` : "No precomputed blend for this entry.";
    $("blendimg").src = E[selected].thumb;
    $("tlabel").textContent = "";
    return;
  }
  label.textContent = `Blend ${E[selected].name} \u2192 ${E[j].name} (latent interpolation, decoded)`;
  slider.disabled = false; slider.max = steps.length + 1; slider.value = 0;
  showStep();
}

function showStep() {
  const slider = $("slider");
  const s = Number(slider.value), steps = pairSteps(selected, target);
  const n = steps.length + 1;
  const src = s === 0 ? E[selected].thumb : (s === n ? E[target].thumb : steps[s - 1]);
  $("blendimg").src = src;
  $("tlabel").textContent = `t = ${(s / n).toFixed(2)}`;
}

// --- wiring --------------------------------------------------------------------------------------

$("slider").addEventListener("input", showStep);
$("compare").addEventListener("change", ev => setCompare(Number(ev.target.value)));
$("open").addEventListener("change", ev => select(Number(ev.target.value)));
$("thetai").addEventListener("input", drawPolar);
$("polarlog").addEventListener("change", drawPolar);
$("phid").addEventListener("input", drawSlice);
$("exposure").addEventListener("input", ev => {
  live.stops = Number(ev.target.value);
  $("exposurelabel").textContent = `${live.stops >= 0 ? "+" : ""}${live.stops.toFixed(1)} stops`;
  if (live.gl && live.drawn && !live.fineJob) toneLive();
});
document.querySelectorAll("input[name=mode]").forEach(r => r.addEventListener("change", ev => {
  live.mode = ev.target.value; requestLive();
}));
$("view").addEventListener("change", ev => { live.view = Number(ev.target.value); requestLive(); });
$("live").addEventListener("dblclick", () => { live.yaw = 0; live.pitch = 0; requestLive(); });
$("resetview").addEventListener("click", () => { live.yaw = 0; live.pitch = 0; requestLive(); });
$("title").textContent = `${DATA.library || "library"}: ${DATA.count} materials`;
const nl = E.filter(e => e.kind === "latent").length;
$("subtitle").textContent =
  (nl ? `model ${DATA.model}; map = first two principal components of the ${nl} latents ` +
   `(${(100 * DATA.pca_explained[0]).toFixed(0)}% + ${(100 * DATA.pca_explained[1]).toFixed(0)}% of the variance); ` : "") +
  `thumbnails ${DATA.render.resolution}x${DATA.render.resolution} under ${DATA.render.lights} lights of the ${DATA.render.envmap} environment` +
  (DATA.skipped && DATA.skipped.length ? `; ${DATA.skipped.length} entries not shown (${DATA.skipped.map(s => s.why).filter((w, k, a) => a.indexOf(w) === k).join("; ")})` : "");
$("envinfo").textContent = `${LIVE.environment.directions.length} median-cut lights of the ${DATA.render.envmap} environment`;
// the live view first: the map's 100 thumbnails are drawn after its first frame
fillPickers();
try { initLive(); } catch (err) { live.error = String(err.message || err); }
live.marks.init = performance.now();
if (live.error) $("livenote").textContent = live.error;
if (E.length) select(DATA.initial || 0);
live.marks.selected = performance.now();
const mapNow = () => { drawMap(); live.marks.map = performance.now(); };
if (live.gl && E.length && NETS[selected]) live.afterFrame.push(mapNow); else mapNow();
