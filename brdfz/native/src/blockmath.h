/* Float32 expm1 and first-quadrant atan2 written without branches or library calls, so that a
 * loop over the points of a block calling them is vectorized by the compiler (libm's expm1f and
 * atan2f are scalar calls and were over half of the evaluator's instructions). Both stay within
 * about 2 ulp of the correctly rounded value on the domains the evaluator uses; the tests compare
 * the evaluator with the float64 reference at every MERL bin. */
#ifndef BRDFZ_BLOCKMATH_H
#define BRDFZ_BLOCKMATH_H

#include <stdint.h>
#include <string.h>

/* cond ? a : b as a bit mask. A plain ?: next to a division lets the compiler move the division
 * into one arm, and a division that runs conditionally may not be vectorized under the default
 * floating-point exception semantics. */
static inline float bz_pick(int cond, float a, float b)
{
    uint32_t ua, ub, m = 0u - (uint32_t)(cond != 0);
    memcpy(&ua, &a, sizeof ua);
    memcpy(&ub, &b, sizeof ub);
    ua = (ua & m) | (ub & ~m);
    memcpy(&a, &ua, sizeof a);
    return a;
}

#define BZ_PI_2F 1.57079632679489661923f
#define BZ_PI_4F 0.78539816339744830962f

/* expm1(x) for x >= 0 (the mainNet's output mapping only sees ReLU outputs times 0.15, and expm1
 * of a non-negative value is non-negative). x = k ln2 + r with |r| <= ln2/2; expm1(x) =
 * 2^k expm1(r) + (2^k - 1), where expm1(r) is a degree-8 Taylor polynomial in Horner form (its
 * truncation error is below 3e-10 relative at |r| = ln2/2) and 2^k - 1 is exact for k <= 24.
 * +inf above 88.72 (float32 overflow), NaN stays NaN; negative x is not supported. */
static inline float bz_expm1_pos(float x)
{
    const float inv_ln2 = 1.44269504088896341f, ln2_hi = 0.693145751953125f, ln2_lo = 1.42860682030941723e-6f;
    /* xs: x where the formula applies (NaN and overflow take the other branch of the result, and
     * never reach the float-to-int conversion); k <= 127 keeps 2^k finite just below overflow */
    int in_range = (x >= 0.0f) & (x <= 88.7228394f);
    float xs = bz_pick(in_range, x, 0.0f);
    float kf = (float)(int32_t)(xs * inv_ln2 + 0.5f); /* round to nearest, xs >= 0 */
    float r;
    kf = bz_pick(kf > 127.0f, 127.0f, kf);
    r = (xs - kf * ln2_hi) - kf * ln2_lo;
    float p = 1.0f / 40320.0f;
    int32_t bits_i = ((int32_t)kf + 127) << 23;
    uint32_t inf_bits = 0x7f800000u;
    float scale, inf, e;
    p = p * r + 1.0f / 5040.0f;
    p = p * r + 1.0f / 720.0f;
    p = p * r + 1.0f / 120.0f;
    p = p * r + 1.0f / 24.0f;
    p = p * r + 1.0f / 6.0f;
    p = p * r + 0.5f;
    p = p * r * r + r; /* expm1(r) = r + r^2 (1/2 + r/6 + ...) */
    memcpy(&scale, &bits_i, sizeof scale);
    memcpy(&inf, &inf_bits, sizeof inf);
    e = scale * p + (scale - 1.0f);
    e = bz_pick(in_range, e, x);      /* NaN stays NaN (unordered comparisons are not vectorized) */
    return bz_pick(x > 88.7228394f, inf, e);
}

/* atan(t) for t in [0, 1]: t above tan(pi/8) is folded by atan(t) = pi/4 + atan((t - 1)/(t + 1)),
 * leaving |u| <= 0.4143, where the odd Taylor series to u^19 is below 1e-8 relative. */
static inline float bz_atan_unit(float t)
{
    int fold = t > 0.41421356f;
    float w = (t - 1.0f) / (t + 1.0f); /* computed for every t, so that the select vectorizes */
    float u = bz_pick(fold, w, t), u2 = u * u;
    float s = -1.0f / 19.0f;
    s = s * u2 + 1.0f / 17.0f;
    s = s * u2 - 1.0f / 15.0f;
    s = s * u2 + 1.0f / 13.0f;
    s = s * u2 - 1.0f / 11.0f;
    s = s * u2 + 1.0f / 9.0f;
    s = s * u2 - 1.0f / 7.0f;
    s = s * u2 + 1.0f / 5.0f;
    s = s * u2 - 1.0f / 3.0f;
    s = (s * u2) * u + u;
    return bz_pick(fold, BZ_PI_4F + s, s);
}

/* atan2(y, x) for y >= 0, x >= 0 (both angles of the features lie in [0, pi/2]); 0 at (0, 0). */
static inline float bz_atan2_pos(float y, float x)
{
    int swap = y > x;
    float num = bz_pick(swap, x, y), den = bz_pick(swap, y, x);
    float a = bz_atan_unit(num / bz_pick(den > 0.0f, den, 1.0f)); /* den == 0 only where num == 0 */
    return bz_pick(swap, BZ_PI_2F - a, a);
}

#endif
