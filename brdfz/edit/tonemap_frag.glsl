#version 300 es
// Linear radiance -> sRGB as brdfz.bench.png.tonemap: exposure, Reinhard x/(1+x) times 1.6, clip, sRGB.
precision highp float;
uniform sampler2D uLinear;
uniform float uExposure;
uniform float uScale;         // linear-target pixels per canvas pixel (a half-resolution frame: 0.5)
out vec4 outColor;
vec3 srgb(vec3 x) {
    x = clamp(x, 0.0, 1.0);
    return mix(12.92 * x, 1.055 * pow(x, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), x));
}
void main() {
    vec4 v = texelFetch(uLinear, ivec2(floor(gl_FragCoord.xy * uScale)), 0);
    if (v.a == 0.0) { outColor = vec4(0.055, 0.059, 0.071, 1.0); return; }
    vec3 x = max(v.rgb * uExposure, 0.0);
    outColor = vec4(srgb(x / (1.0 + x) * 1.6), 1.0);
}
