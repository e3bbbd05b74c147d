/* mainNet bodies (spec section 7.2): the fixed fields before the payload frame, the payload size
 * each dtype needs, and dequantization of the payload to float32 (the values a renderer uses). */
#include <string.h>

#include "internal.h"

#define MSG(code, ...) bz_fail(error, code, entry, -1, __VA_ARGS__)

enum tensor_kind { T_F32, T_F16, T_I8_COLUMNS, T_I8_TENSOR };

/* How layer i (0-based) of n stores W (which = 0) or b (which = 1) in each dtype. */
static enum tensor_kind tensor_kind(brdfz_dtype dtype, uint32_t i, uint32_t n, int which)
{
    switch (dtype) {
    case BRDFZ_DTYPE_FLOAT32: return T_F32;
    case BRDFZ_DTYPE_FLOAT16: return T_F16;
    case BRDFZ_DTYPE_MIXED:
        return (i == 0 || i == n - 1 || which) ? T_F16 : T_I8_COLUMNS;
    case BRDFZ_DTYPE_MIXED8:
        if (i == 0)
            return T_F16;
        if (!which)
            return T_I8_COLUMNS;
        return i == n - 1 ? T_F16 : T_I8_TENSOR;
    case BRDFZ_DTYPE_INT8: break;
    }
    return T_F32; /* int8 has its own layout */
}

static uint64_t tensor_bytes(enum tensor_kind kind, uint64_t count, uint64_t cols)
{
    switch (kind) {
    case T_F32: return 4 * count;
    case T_F16: return 2 * count;
    case T_I8_COLUMNS: return count + 2 * cols;
    case T_I8_TENSOR: return count + 2;
    }
    return 0;
}

brdfz_result bz_mainnet_plan(const uint8_t *body, size_t size, int major, int residual, brdfz_mainnet *net,
                             size_t *head, uint64_t *payload_size, brdfz_error *error, int32_t entry,
                             const char *where)
{
    uint32_t L, l;
    uint64_t params = 0, bytes = 0;
    int code;
    const char *what;
    memset(net, 0, sizeof *net);
    net->residual = residual;
    what = bz_net_what(net);
    if (size < 3)
        return MSG(BRDFZ_INVALID_FIELD, "%s: %s body size mismatch (%zu bytes)", where, what, size);
    if (body[0] != 1)
        return MSG(BRDFZ_INVALID_FIELD, "%s: unsupported %s architecture %d", where, what, body[0]);
    code = body[1];
    if (code < 1 || code > 5 || (major == 1 && code > 3))
        return MSG(BRDFZ_INVALID_FIELD, "%s: unknown %s dtype code %d", where, what, code);
    L = body[2];
    if (L < 1 || L > BZ_MAX_LAYERS)
        return MSG(BRDFZ_INVALID_FIELD, "%s: invalid %s layer count %u (1 to %u)", where, what, L, BZ_MAX_LAYERS);
    *head = 3 + 2 * (size_t)(L + 1);
    if (size < *head)
        return MSG(BRDFZ_INVALID_FIELD, "%s: %s body size mismatch (%zu bytes, widths need %zu)", where, what, size, *head);
    net->dtype = (brdfz_dtype)code;
    net->layers = L;
    for (l = 0; l <= L; l++) {
        net->widths[l] = bz_u16(body + 3 + 2 * l);
        if (net->widths[l] > net->max_width)
            net->max_width = net->widths[l];
    }
    if (net->widths[0] != 4 || net->widths[L] != 3)
        return MSG(BRDFZ_INVALID_FIELD, "%s: invalid %s widths: they must start with 4 and end with 3", where, what);
    for (l = 0; l <= L; l++)
        if (net->widths[l] < 1 || net->widths[l] > BZ_MAX_WIDTH)
            return MSG(BRDFZ_INVALID_FIELD, "%s: invalid %s widths: layer widths must be 1 to %u", where, what, BZ_MAX_WIDTH);
    for (l = 0; l < L; l++)
        params += (uint64_t)net->widths[l] * net->widths[l + 1] + net->widths[l + 1];
    if (params > BZ_MAX_PARAMS)
        return MSG(BRDFZ_LIMIT, "%s: invalid %s widths: mainNet has %llu parameters, the limit is %u", where, what,
                   (unsigned long long)params, BZ_MAX_PARAMS);
    if (net->dtype == BRDFZ_DTYPE_INT8) {
        bytes = params + 8 * (uint64_t)L;
    } else {
        for (l = 0; l < L; l++) {
            uint64_t in = net->widths[l], out = net->widths[l + 1];
            bytes += tensor_bytes(tensor_kind(net->dtype, l, L, 0), in * out, out);
            bytes += tensor_bytes(tensor_kind(net->dtype, l, L, 1), out, 1);
        }
    }
    *payload_size = bytes;
    return BRDFZ_OK;
}

/* One tensor of `count` values (cols columns for per-column scales) from p, into dst. */
static brdfz_result read_tensor(enum tensor_kind kind, const uint8_t **p, uint64_t count, uint64_t cols,
                                float *dst, const char *label, const char *what, brdfz_error *error, int32_t entry,
                                const char *where)
{
    uint64_t i;
    const uint8_t *s = *p;
    if (kind == T_F32 || kind == T_F16) {
        for (i = 0; i < count; i++) {
            float v = kind == T_F32 ? bz_f32(s + 4 * i) : bz_f16(s + 2 * i);
            if (!bz_is_finite(v))
                return MSG(BRDFZ_INVALID_FIELD, "%s: invalid %s weights: a %s %s is NaN or infinite", where, what,
                           kind == T_F32 ? "float32" : "float16", label);
            dst[i] = v;
        }
        *p = s + (kind == T_F32 ? 4 : 2) * count;
        return BRDFZ_OK;
    } else {
        uint64_t n_scales = kind == T_I8_COLUMNS ? cols : 1;
        float scales[BZ_MAX_WIDTH];
        const int8_t *q;
        for (i = 0; i < n_scales; i++) {
            scales[i] = bz_f16(s + 2 * i);
            if (!bz_is_finite(scales[i]))
                return MSG(BRDFZ_INVALID_FIELD, "%s: invalid %s weights: an int8 scale is NaN or infinite", where, what);
            if (s[2 * i + 1] & 0x80)
                return MSG(BRDFZ_INVALID_FIELD, "%s: invalid %s weights: an int8 scale is negative", where, what);
        }
        q = (const int8_t *)(s + 2 * n_scales);
        for (i = 0; i < count; i++) {
            if (q[i] == -128)
                return MSG(BRDFZ_INVALID_FIELD, "%s: invalid %s weights: int8 value -128 is reserved", where, what);
            dst[i] = scales[i % n_scales] * (float)q[i];
        }
        *p = s + 2 * n_scales + count;
        return BRDFZ_OK;
    }
}

brdfz_result bz_mainnet_load(const bz_alloc *a, brdfz_mainnet *net, const uint8_t *payload, size_t size,
                             brdfz_error *error, int32_t entry, const char *where)
{
    uint32_t L = net->layers, l;
    uint64_t params = 0, at = 0;
    const uint8_t *p = payload;
    const char *what = bz_net_what(net);
    brdfz_result r;
    (void)size; /* the frame header check made it exactly the size bz_mainnet_plan computed */
    for (l = 0; l < L; l++)
        params += (uint64_t)net->widths[l] * net->widths[l + 1] + net->widths[l + 1];
    net->storage = (float *)bz_calloc(a, (size_t)params, sizeof(float));
    if (!net->storage)
        return MSG(BRDFZ_OUT_OF_MEMORY, "%s: out of memory for the %s weights", where, what);
    net->alloc = a;
    for (l = 0; l < L; l++) {
        uint64_t in = net->widths[l], out = net->widths[l + 1];
        net->W[l] = net->storage + at;
        at += in * out;
        net->b[l] = net->storage + at;
        at += out;
    }
    if (net->dtype == BRDFZ_DTYPE_INT8) {
        /* 2L float32 scales first, then every tensor's q */
        const int8_t *q = (const int8_t *)(payload + 8 * L);
        uint32_t t;
        for (t = 0; t < 2 * L; t++) {
            float s = bz_f32(payload + 4 * t);
            if (!bz_is_finite(s))
                return MSG(BRDFZ_INVALID_FIELD, "%s: invalid %s weights: an int8 scale is NaN or infinite", where, what);
        }
        for (t = 0; t < 2 * L; t++)
            if (payload[4 * t + 3] & 0x80)
                return MSG(BRDFZ_INVALID_FIELD, "%s: invalid %s weights: an int8 scale is negative", where, what);
        for (t = 0; t < 2 * L; t++) {
            float s = bz_f32(payload + 4 * t), *dst = (t & 1) ? net->b[t / 2] : net->W[t / 2];
            uint64_t n = (t & 1) ? net->widths[t / 2 + 1] : (uint64_t)net->widths[t / 2] * net->widths[t / 2 + 1], i;
            for (i = 0; i < n; i++) {
                if (q[i] == -128)
                    return MSG(BRDFZ_INVALID_FIELD, "%s: invalid %s weights: int8 value -128 is reserved", where, what);
                dst[i] = s * (float)q[i];
            }
            q += n;
        }
        return BRDFZ_OK;
    }
    for (l = 0; l < L; l++) {
        uint64_t in = net->widths[l], out = net->widths[l + 1];
        r = read_tensor(tensor_kind(net->dtype, l, L, 0), &p, in * out, out, net->W[l], "weight", what, error, entry, where);
        if (r != BRDFZ_OK)
            return r;
        r = read_tensor(tensor_kind(net->dtype, l, L, 1), &p, out, 1, net->b[l], "bias", what, error, entry, where);
        if (r != BRDFZ_OK)
            return r;
    }
    return BRDFZ_OK;
}

void bz_mainnet_release(const bz_alloc *a, brdfz_mainnet *net)
{
    if (net) {
        bz_free(a, net->storage);
        net->storage = NULL;
    }
}
