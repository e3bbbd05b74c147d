#version 300 es
// The explorer's live sphere: linear radiance of one or two entries under directional lights,
// written to a float target (the tone map is a second pass, so exposure changes cost nothing).
// f_r comes from each entry's feature grid (a latent's decoded values, uploaded from the page; a
// mainNet entry's network evaluated on the GPU by table_frag.glsl), interpolated trilinearly at the
// features of (wi, wo), then spec section 10's output mapping and the entry's gain and mean-cos
// form; 0 below the horizon. The two grids may differ in size.
precision highp float;
precision highp int;
precision highp sampler3D;

uniform sampler3D uTableA;
uniform sampler3D uTableB;
uniform vec4 uPostA;          // gain rgb, mean-cos flag
uniform vec4 uPostB;
uniform vec3 uSizeA;          // NU, NV, NW of each grid
uniform vec3 uSizeB;
uniform int uView;            // 0 A, 1 B, 2 split (A left, B right), 3 |A - B|
uniform int uNumLights;
uniform vec4 uDir[MAXL];      // world directions towards the lights
uniform vec4 uIrr[MAXL];      // irradiance per channel
uniform mat3 uRot;            // the drag's rotation of the lights
uniform float uRes;
out vec4 outColor;
const float HALF_PI = 1.5707963267948966;


// spec section 10's output mapping, f_r = expm1^4(0.15 y), as exp(v) - 1: its rounding near v = 0
// is absolute, below 1e-7 of f_r, where the sphere's radiance is judged in absolute terms
vec3 unmap(vec3 y) {
    vec3 v = 0.15 * y;
    v = exp(v) - 1.0;
    v = exp(v) - 1.0;
    v = exp(v) - 1.0;
    return exp(v) - 1.0;
}

// spec section 10's features without acos/atan2 of nearly equal values (well conditioned in float32)
vec4 features(vec3 wi, vec3 wo) {
    vec3 h = normalize(wi + wo);
    float r = sqrt(h.x * h.x + h.y * h.y);
    float theta_h = r > 0.0 ? atan(r, h.z) : 0.0;
    float c = r > 0.0 ? h.x / r : 1.0;
    float s = r > 0.0 ? h.y / r : 0.0;
    vec3 t = vec3(c * wi.x + s * wi.y, -s * wi.x + c * wi.y, wi.z);
    vec3 d = vec3(h.z * t.x - r * t.z, t.y, r * t.x + h.z * t.z);
    float q = d.x * d.x + d.y * d.y;
    float theta_d = (q == 0.0 && d.z > 0.0) ? 0.0 : atan(sqrt(q), d.z);
    float sin2phi = q > 0.0 ? 2.0 * d.x * d.y / q : 0.0;
    float cos2phi = q > 0.0 ? (d.x * d.x - d.y * d.y) / q : 1.0;
    return vec4(sqrt(theta_h / HALF_PI), theta_d / HALF_PI, sin2phi, cos2phi);
}

// the grid's texture coordinates of features x: node i of NU at (i + 0.5) / NU; phi_d wraps
vec3 gridCoord(vec4 x, vec3 uSize) {
    float w = atan(x.z, x.w) / 6.283185307179586;       // phi_d / pi, from (sin 2 phi_d, cos 2 phi_d)
    w = w < 0.0 ? w + 1.0 : w;
    return vec3((x.x * (uSize.x - 1.0) + 0.5) / uSize.x, (x.y * (uSize.y - 1.0) + 0.5) / uSize.y,
                (w * uSize.z + 0.5) / uSize.z);
}

vec3 post(vec3 y, vec4 p, vec3 wi, vec3 wo) {
    vec3 f = unmap(y);
    if (p.w > 0.5) f /= max(0.5 * (wi.z + wo.z), 1e-3);       // the latent's mean-cos form
    return f * p.xyz;
}

void main() {
    vec2 p = gl_FragCoord.xy / uRes * 2.0 - 1.0;
    float rr = p.x * p.x + p.y * p.y;
    if (rr >= 1.0) { outColor = vec4(0.0); return; }
    float z = sqrt(1.0 - rr);
    vec3 n = normalize(vec3(-z, -p.x, p.y));       // camera at -X, image right = -Y, up = +Z
    vec3 helper = abs(n.z) < 0.9 ? vec3(0.0, 0.0, 1.0) : vec3(1.0, 0.0, 0.0);
    vec3 t = normalize(cross(helper, n));
    vec3 bt = cross(n, t);
    vec3 wo = vec3(-1.0, 0.0, 0.0);
    vec3 wol = vec3(dot(t, wo), dot(bt, wo), dot(n, wo));
    bool useB = uView == 1 || (uView == 2 && p.x > 0.0);
    vec3 L = vec3(0.0), L2 = vec3(0.0);
    for (int l = 0; l < MAXL; ++l) {
        if (l >= uNumLights) break;
        vec3 wl = uRot * uDir[l].xyz;
        float ci = dot(n, wl);
        if (ci <= 0.0 || wol.z <= 0.0) continue;            // below the horizon: f_r = 0
        vec3 wil = vec3(dot(t, wl), dot(bt, wl), ci);
        vec3 e = ci * uIrr[l].rgb;
        vec4 x = features(wil, wol);
        vec3 ga = gridCoord(x, uSizeA), gb = gridCoord(x, uSizeB);
        if (useB) L += post(texture(uTableB, gb).rgb, uPostB, wil, wol) * e;
        else L += post(texture(uTableA, ga).rgb, uPostA, wil, wol) * e;
        if (uView == 3) L2 += post(texture(uTableB, gb).rgb, uPostB, wil, wol) * e;
    }
    outColor = vec4(uView == 3 ? abs(L - L2) : L, 1.0);
}
