#version 300 es
// A mainNet entry's network on a grid of its own input features (a latent's grid comes decoded in
// the page): texel (i, j) of layer k holds the mapped output y (plus the entry's mapped offset) at
// x = (i / (NU-1), j / (NV-1), sin 2 pi k/NW, cos 2 pi k/NW), i.e. sqrt(theta_h / (pi/2)),
// theta_d / (pi/2), sin 2 phi_d, cos 2 phi_d. Written once per entry; the sphere (live_frag.glsl)
// interpolates it. One shader for every entry: the weights sit in a uniform block, packed by
// brdfz/edit/viewer.py (per layer, per 4 outputs: a bias vec4, then one mat4 per 4 inputs; then
// (gain, mean-cos flag) and (offset, 0)); another entry uploads its weights.
precision highp float;
precision highp int;

layout(std140) uniform Net { vec4 P[NP]; };
uniform int uGroups[9];       // layer widths in groups of 4 (inputs first)
uniform int uLayers;
uniform int uLayer;           // k
uniform vec3 uSize;           // NU, NV, NW
out vec4 outColor;

void main() {
    vec4 a[16];
    vec4 b[16];
    float w = 6.283185307179586 * float(uLayer) / uSize.z;
    a[0] = vec4(floor(gl_FragCoord.x) / (uSize.x - 1.0), floor(gl_FragCoord.y) / (uSize.y - 1.0), sin(w), cos(w));
    int off = 0;
    for (int l = 0; l < 8; ++l) {
        if (l >= uLayers) break;
        int gi = uGroups[l];
        int go = uGroups[l + 1];
        for (int g = 0; g < 16; ++g) {
            if (g >= go) break;
            vec4 acc = P[off];
            off += 1;
            for (int k = 0; k < 16; ++k) {
                if (k >= gi) break;
                acc += mat4(P[off], P[off + 1], P[off + 2], P[off + 3]) * a[k];
                off += 4;
            }
            b[g] = max(acc, 0.0);          // ReLU after every layer, the last included
        }
        for (int g = 0; g < 16; ++g) {
            if (g >= go) break;
            a[g] = b[g];
        }
    }
    outColor = vec4(a[0].xyz + P[off + 1].xyz, 1.0);
}
