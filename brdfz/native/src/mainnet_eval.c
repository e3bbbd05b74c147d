/* Batched mainNet evaluation in float32 (spec section 10). Points go through the network in
 * blocks of BZ_BLOCK, each activation stored point-minor (a[i][p]), so every inner loop runs over
 * the points of a block with one weight broadcast: contiguous, branch-free, and vectorized by the
 * compiler for whatever SIMD the user's CFLAGS allow (-O3 -march=native, or portable by default). */
#include <float.h>
#include <math.h>
#include <string.h>

#include "blockmath.h"
#include "internal.h"

#ifndef BZ_BLOCK
#define BZ_BLOCK 32
#endif
#define STACK_WIDTH 64 /* widest layer evaluated with stack scratch; wider nets allocate */
#define HALF_PI_F 1.57079632679489661923f
#define HALF_PI 1.57079632679489661923

typedef struct scratch {
    float *a, *b;
} scratch;

/* out[j][p] = max(b[j] + sum_i W[i][j] in[i][p], lo), four outputs at a time to reuse each input load:
 * lo = 0 is the ReLU, lo = -FLT_MAX the identity on finite sums (the last layer of a residual network) */
static void dense(const float *restrict W, const float *restrict bias, uint32_t nin, uint32_t nout,
                  const float *restrict in, float *restrict out, float lo)
{
    uint32_t i, j = 0;
    int p;
    for (; j + 4 <= nout; j += 4) {
        float acc0[BZ_BLOCK], acc1[BZ_BLOCK], acc2[BZ_BLOCK], acc3[BZ_BLOCK];
        for (p = 0; p < BZ_BLOCK; p++) {
            acc0[p] = bias[j];
            acc1[p] = bias[j + 1];
            acc2[p] = bias[j + 2];
            acc3[p] = bias[j + 3];
        }
        for (i = 0; i < nin; i++) {
            const float *x = in + (size_t)i * BZ_BLOCK, *w = W + (size_t)i * nout + j;
            float w0 = w[0], w1 = w[1], w2 = w[2], w3 = w[3];
            for (p = 0; p < BZ_BLOCK; p++) {
                acc0[p] += w0 * x[p];
                acc1[p] += w1 * x[p];
                acc2[p] += w2 * x[p];
                acc3[p] += w3 * x[p];
            }
        }
        for (p = 0; p < BZ_BLOCK; p++) {
            out[(size_t)j * BZ_BLOCK + p] = acc0[p] > lo ? acc0[p] : lo;
            out[(size_t)(j + 1) * BZ_BLOCK + p] = acc1[p] > lo ? acc1[p] : lo;
            out[(size_t)(j + 2) * BZ_BLOCK + p] = acc2[p] > lo ? acc2[p] : lo;
            out[(size_t)(j + 3) * BZ_BLOCK + p] = acc3[p] > lo ? acc3[p] : lo;
        }
    }
    for (; j < nout; j++) {
        float acc[BZ_BLOCK];
        for (p = 0; p < BZ_BLOCK; p++)
            acc[p] = bias[j];
        for (i = 0; i < nin; i++) {
            const float *x = in + (size_t)i * BZ_BLOCK;
            float w = W[(size_t)i * nout + j];
            for (p = 0; p < BZ_BLOCK; p++)
                acc[p] += w * x[p];
        }
        for (p = 0; p < BZ_BLOCK; p++)
            out[(size_t)j * BZ_BLOCK + p] = acc[p] > lo ? acc[p] : lo;
    }
}

/* The network on the features x[4][BZ_BLOCK] (in s->a); y[3][BZ_BLOCK] is returned (a residual
 * network's r: no ReLU after its last layer). */
static const float *network(const brdfz_mainnet *net, scratch *s)
{
    float *in = s->a, *out = s->b, *t;
    uint32_t l;
    for (l = 0; l < net->layers; l++) {
        float lo = net->residual && l + 1 == net->layers ? -FLT_MAX : 0.0f;
        dense(net->W[l], net->b[l], net->widths[l], net->widths[l + 1], in, out, lo);
        t = in, in = out, out = t;
    }
    return in;
}

/* A residual's r for the first `count` points of a block, interleaved, below the horizon too. */
static void interleave(const float *y, size_t count, float *r)
{
    size_t p;
    int c;
    for (p = 0; p < count; p++)
        for (c = 0; c < 3; c++)
            r[3 * p + c] = y[c * BZ_BLOCK + p];
}

/* f_r = expm1^4(0.15 y) for the first `count` points of a block, 0 where mask[p] is 0. The whole
 * block is mapped channel by channel (a vectorized loop), then interleaved into RGB. */
static void unmap(const float *y, const unsigned char *mask, size_t count, float *rgb)
{
    float f[3 * BZ_BLOCK];
    size_t p;
    int c;
    for (c = 0; c < 3; c++) {
        const float *yc = y + c * BZ_BLOCK;
        float *fc = f + c * BZ_BLOCK;
        for (p = 0; p < BZ_BLOCK; p++) {
            float v = bz_expm1_pos(bz_expm1_pos(bz_expm1_pos(bz_expm1_pos(0.15f * yc[p]))));
            fc[p] = bz_pick(mask[p], v, 0.0f);
        }
    }
    for (p = 0; p < count; p++)
        for (c = 0; c < 3; c++)
            rgb[3 * p + c] = f[c * BZ_BLOCK + p];
}

static brdfz_result scratch_open(const brdfz_mainnet *net, float *stack, scratch *s, brdfz_error *error)
{
    if (net->max_width <= STACK_WIDTH) {
        s->a = stack;
        s->b = stack + STACK_WIDTH * BZ_BLOCK;
        return BRDFZ_OK;
    }
    s->a = (float *)bz_calloc(net->alloc, (size_t)2 * net->max_width * BZ_BLOCK, sizeof(float));
    if (!s->a)
        return bz_fail(error, BRDFZ_OUT_OF_MEMORY, -1, -1, "out of memory for the evaluation scratch");
    s->b = s->a + (size_t)net->max_width * BZ_BLOCK;
    return BRDFZ_OK;
}

static void scratch_close(const brdfz_mainnet *net, float *stack, scratch *s)
{
    if (s->a != stack)
        bz_free(net->alloc, s->a);
}

/* The features of spec section 10 from unit directions, by its trig-free procedure, for the
 * points start .. start + count - 1 into x[4][BZ_BLOCK] (point-minor), mask[p] = above the
 * horizon. theta_h and theta_d come from atan2(sin, cos), the rotation into h's frame uses the
 * cosines and sines taken straight from h, and sin(2 phi_d), cos(2 phi_d) come from the rotated
 * vector's x and y. The vector rotated is p = (wi - wo) / 2, wi's part across h: wi itself would
 * cancel where wi is close to h (small theta_d), costing float32 up to 1e-5 in sin/cos(2 phi_d)
 * and 3e-4 relative in f_r, while wi - wo is exact there (Sterbenz). Every quantity is computed
 * for every point and chosen by selects, with safe denominators, so that the loop vectorizes
 * (square roots too, where the build has -fno-math-errno, as the Makefile's does); lanes past
 * `count` repeat the first point and are masked off. */
static void direction_features(const float *wi, const float *wo, size_t start, size_t count, float *x,
                               unsigned char *mask)
{
    float d[6][BZ_BLOCK]; /* wi and wo, coordinate-major */
    size_t p;
    for (p = 0; p < BZ_BLOCK; p++) {
        size_t k = 3 * (start + (p < count ? p : 0));
        d[0][p] = wi[k], d[1][p] = wi[k + 1], d[2][p] = wi[k + 2];
        d[3][p] = wo[k], d[4][p] = wo[k + 1], d[5][p] = wo[k + 2];
    }
    for (p = 0; p < BZ_BLOCK; p++) {
        float ix = d[0][p], iy = d[1][p], iz = d[2][p], ox = d[3][p], oy = d[4][p], oz = d[5][p];
        float hx = ix + ox, hy = iy + oy, hz = iz + oz;
        float len2 = hx * hx + hy * hy + hz * hz;
        float inv = 1.0f / sqrtf(bz_pick(len2 > 0.0f, len2, 1.0f));
        float r, rs, c, s, px, py, pz, dx, dy, dz, q, qs, theta_h, theta_d;
        hx *= inv, hy *= inv, hz *= inv;
        hz = bz_pick(hz > 0.0f, hz, 0.0f);                       /* below the horizon: masked anyway */
        r = sqrtf(hx * hx + hy * hy);                             /* sin theta_h */
        theta_h = bz_atan2_pos(r, hz);
        rs = bz_pick(r > 0.0f, r, 1.0f);
        c = bz_pick(r > 0.0f, hx / rs, 1.0f);                     /* cos phi_h */
        s = bz_pick(r > 0.0f, hy / rs, 0.0f);                     /* sin phi_h */
        px = 0.5f * (ix - ox), py = 0.5f * (iy - oy), pz = 0.5f * (iz - oz);
        dx = hz * (c * px + s * py) - r * pz;                     /* rotate_y(rotate_z(p, -phi_h), -theta_h) */
        dy = -s * px + c * py;
        dz = ix * hx + iy * hy + iz * hz;                         /* cos theta_d */
        dz = bz_pick(dz > 0.0f, dz, 0.0f);
        q = dx * dx + dy * dy;                                    /* sin^2 theta_d */
        qs = bz_pick(q > 0.0f, q, 1.0f);
        theta_d = bz_atan2_pos(sqrtf(q), dz);
        x[p] = sqrtf(theta_h / HALF_PI_F);
        x[BZ_BLOCK + p] = theta_d / HALF_PI_F;
        x[2 * BZ_BLOCK + p] = bz_pick(q > 0.0f, 2.0f * dx * dy / qs, 0.0f);
        x[3 * BZ_BLOCK + p] = bz_pick(q > 0.0f, (dx * dx - dy * dy) / qs, 1.0f);
    }
    for (p = 0; p < BZ_BLOCK; p++) /* apart: a byte store in the loop above keeps SSE2 from vectorizing it */
        mask[p] = (unsigned char)((d[2][p] > 0.0f) & (d[5][p] > 0.0f) & (p < count));
}

/* The features from Rusinkiewicz angles in double, rounded once to float32; 0 below the horizon. */
static int angle_features(double th, double td, double pd, float x[4])
{
    double a = cos(th) * cos(td), b = sin(th) * sin(td) * cos(pd);
    x[0] = (float)sqrt((th > 0.0 ? th : 0.0) / HALF_PI);
    x[1] = (float)(td / HALF_PI);
    x[2] = (float)sin(2.0 * pd);
    x[3] = (float)cos(2.0 * pd);
    return a - b > 0.0 && a + b > 0.0;
}

/* Fills x[4][BZ_BLOCK] and mask[BZ_BLOCK] for the points start .. start + count - 1 of src. */
typedef void (*features_fn)(const void *src, size_t start, size_t count, float *x, unsigned char *mask);

static void from_dirs(const void *src, size_t start, size_t count, float *x, unsigned char *mask)
{
    const float *const *d = (const float *const *)src;
    direction_features(d[0], d[1], start, count, x, mask);
}

typedef int (*point_features_fn)(const void *src, size_t k, float x[4]);

static void point_by_point(point_features_fn features, const void *src, size_t start, size_t count, float *x,
                           unsigned char *mask)
{
    size_t p;
    for (p = 0; p < BZ_BLOCK; p++) {
        float v[4] = {0.0f, 0.0f, 0.0f, 0.0f};
        mask[p] = (unsigned char)(p < count ? features(src, start + p, v) : 0);
        x[p] = v[0], x[BZ_BLOCK + p] = v[1], x[2 * BZ_BLOCK + p] = v[2], x[3 * BZ_BLOCK + p] = v[3];
    }
}

static int angle_point(const void *src, size_t k, float x[4])
{
    const double *a = (const double *)src + 3 * k;
    return angle_features(a[0], a[1], a[2], x);
}

static int bin_point(const void *src, size_t k, float x[4])
{
    double a[3];
    brdfz_merl_bin_angles(((const uint32_t *)src)[k], a);
    return angle_features(a[0], a[1], a[2], x);
}

static void from_angles(const void *src, size_t start, size_t count, float *x, unsigned char *mask)
{
    point_by_point(angle_point, src, start, count, x, mask);
}

static void from_bins(const void *src, size_t start, size_t count, float *x, unsigned char *mask)
{
    point_by_point(bin_point, src, start, count, x, mask);
}

/* BRDFZ_OK if net is the kind of network `fn` evaluates (residual: a latent's residual). */
static brdfz_result check_net(const brdfz_mainnet *net, int residual, const char *fn, brdfz_error *error)
{
    if (!net)
        return bz_fail(error, BRDFZ_BAD_ARGUMENT, -1, -1, "%s: NULL argument", fn);
    if (net->residual != residual)
        return bz_fail(error, BRDFZ_BAD_ARGUMENT, -1, -1, "%s: %s", fn,
                       residual ? "not a residual network (a mainnet entry's: use brdfz_mainnet_eval)"
                                : "a latent's residual network (use brdfz_residual_eval)");
    return BRDFZ_OK;
}

/* f_r (a mainnet) or r (a residual: residual = 1) at n points of src. */
static brdfz_result run(const brdfz_mainnet *net, int residual, features_fn features, const void *src, size_t n,
                        float *rgb, brdfz_error *error)
{
    float stack[2 * STACK_WIDTH * BZ_BLOCK];
    unsigned char mask[BZ_BLOCK];
    scratch s = {NULL, NULL};
    size_t start;
    const char *fn = residual ? "brdfz_residual_eval" : "brdfz_mainnet_eval";
    brdfz_result r = check_net(net, residual, fn, error);
    if (r != BRDFZ_OK)
        return r;
    if (n && (!src || !rgb))
        return bz_fail(error, BRDFZ_BAD_ARGUMENT, -1, -1, "%s: NULL argument", fn);
    r = scratch_open(net, stack, &s, error);
    if (r != BRDFZ_OK)
        return r;
    for (start = 0; start < n; start += BZ_BLOCK) {
        size_t count = n - start < BZ_BLOCK ? n - start : BZ_BLOCK;
        features(src, start, count, s.a, mask);
        if (residual)
            interleave(network(net, &s), count, rgb + 3 * start);
        else
            unmap(network(net, &s), mask, count, rgb + 3 * start);
    }
    scratch_close(net, stack, &s);
    return bz_ok(error);
}

brdfz_result brdfz_mainnet_eval(const brdfz_mainnet *net, const float *wi, const float *wo, size_t n,
                                float *rgb, brdfz_error *error)
{
    const float *dirs[2];
    dirs[0] = wi, dirs[1] = wo;
    if (n && (!wi || !wo))
        return bz_fail(error, BRDFZ_BAD_ARGUMENT, -1, -1, "brdfz_mainnet_eval: NULL direction array");
    return run(net, 0, from_dirs, dirs, n, rgb, error);
}

brdfz_result brdfz_mainnet_eval_angles(const brdfz_mainnet *net, const double *angles, size_t n,
                                       float *rgb, brdfz_error *error)
{
    return run(net, 0, from_angles, angles, n, rgb, error);
}

brdfz_result brdfz_residual_eval(const brdfz_mainnet *residual, const float *wi, const float *wo, size_t n,
                                 float *r, brdfz_error *error)
{
    const float *dirs[2];
    dirs[0] = wi, dirs[1] = wo;
    if (n && (!wi || !wo))
        return bz_fail(error, BRDFZ_BAD_ARGUMENT, -1, -1, "brdfz_residual_eval: NULL direction array");
    return run(residual, 1, from_dirs, dirs, n, r, error);
}

brdfz_result brdfz_residual_eval_angles(const brdfz_mainnet *residual, const double *angles, size_t n,
                                        float *r, brdfz_error *error)
{
    return run(residual, 1, from_angles, angles, n, r, error);
}

brdfz_result brdfz_mainnet_eval_bins(const brdfz_mainnet *net, const uint32_t *bins, size_t n,
                                     float *rgb, brdfz_error *error)
{
    size_t k;
    for (k = 0; k < n && bins; k++)
        if (bins[k] >= BRDFZ_MERL_BINS)
            return bz_fail(error, BRDFZ_BAD_ARGUMENT, -1, -1, "brdfz_mainnet_eval_bins: bin %lu is not below %d",
                           (unsigned long)bins[k], BRDFZ_MERL_BINS);
    return run(net, 0, from_bins, bins, n, rgb, error);
}

void brdfz_merl_bin_angles(uint32_t bin, double angles[3])
{
    uint32_t k = bin % BRDFZ_MERL_PD, j = (bin / BRDFZ_MERL_PD) % BRDFZ_MERL_TD, i = bin / (BRDFZ_MERL_PD * BRDFZ_MERL_TD);
    double t = (i + 0.5) / BRDFZ_MERL_TH;
    angles[0] = t * t * HALF_PI;
    angles[1] = (j + 0.5) / BRDFZ_MERL_TD * HALF_PI;
    angles[2] = (k + 0.5) / BRDFZ_MERL_PD * 3.14159265358979323846;
}

brdfz_result brdfz_mainnet_merl_table(const brdfz_mainnet *net, float *rgb, brdfz_error *error)
{
    /* per-axis features and cosines once; the bins above the horizon in blocks */
    float x0[BRDFZ_MERL_TH], x1[BRDFZ_MERL_TD], x2[BRDFZ_MERL_PD], x3[BRDFZ_MERL_PD];
    double cth[BRDFZ_MERL_TH], sth[BRDFZ_MERL_TH], ctd[BRDFZ_MERL_TD], std_[BRDFZ_MERL_TD], cpd[BRDFZ_MERL_PD];
    float stack[2 * STACK_WIDTH * BZ_BLOCK], out[3 * BZ_BLOCK];
    unsigned char ones[BZ_BLOCK];
    uint32_t where[BZ_BLOCK], bin;
    size_t fill = 0, p;
    scratch s = {NULL, NULL};
    brdfz_result r;
    r = check_net(net, 0, "brdfz_mainnet_merl_table", error);
    if (r != BRDFZ_OK)
        return r;
    if (!rgb)
        return bz_fail(error, BRDFZ_BAD_ARGUMENT, -1, -1, "brdfz_mainnet_merl_table: NULL argument");
    for (bin = 0; bin < BRDFZ_MERL_PD; bin++) {
        double a[3];
        float x[4];
        brdfz_merl_bin_angles(bin, a); /* i = j = 0, k = bin */
        angle_features(a[0], a[1], a[2], x);
        x2[bin] = x[2], x3[bin] = x[3], cpd[bin] = cos(a[2]);
        if (bin < BRDFZ_MERL_TH) {
            brdfz_merl_bin_angles(bin * BRDFZ_MERL_PD * BRDFZ_MERL_TD + bin * BRDFZ_MERL_PD, a);
            angle_features(a[0], a[1], a[2], x);
            x0[bin] = x[0], x1[bin] = x[1];
            cth[bin] = cos(a[0]), sth[bin] = sin(a[0]), ctd[bin] = cos(a[1]), std_[bin] = sin(a[1]);
        }
    }
    r = scratch_open(net, stack, &s, error);
    if (r != BRDFZ_OK)
        return r;
    memset(ones, 1, sizeof ones);
    for (bin = 0; bin <= BRDFZ_MERL_BINS; bin++) {
        if (bin < BRDFZ_MERL_BINS) {
            uint32_t k = bin % BRDFZ_MERL_PD, j = (bin / BRDFZ_MERL_PD) % BRDFZ_MERL_TD,
                     i = bin / (BRDFZ_MERL_PD * BRDFZ_MERL_TD);
            double a = cth[i] * ctd[j], b = sth[i] * std_[j] * cpd[k];
            if (!(a - b > 0.0 && a + b > 0.0)) {
                rgb[3 * (size_t)bin] = rgb[3 * (size_t)bin + 1] = rgb[3 * (size_t)bin + 2] = -1.0f;
                continue;
            }
            s.a[fill] = x0[i], s.a[BZ_BLOCK + fill] = x1[j];
            s.a[2 * BZ_BLOCK + fill] = x2[k], s.a[3 * BZ_BLOCK + fill] = x3[k];
            where[fill++] = bin;
            if (fill < BZ_BLOCK)
                continue;
        } else if (!fill) {
            break;
        }
        for (p = fill; p < BZ_BLOCK; p++)
            s.a[p] = s.a[BZ_BLOCK + p] = s.a[2 * BZ_BLOCK + p] = s.a[3 * BZ_BLOCK + p] = 0.0f;
        unmap(network(net, &s), ones, fill, out);
        for (p = 0; p < fill; p++)
            memcpy(rgb + 3 * (size_t)where[p], out + 3 * p, 3 * sizeof(float));
        fill = 0;
    }
    scratch_close(net, stack, &s);
    return bz_ok(error);
}
