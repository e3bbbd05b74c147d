/* Compact metadata (spec section 9.3): 3-byte items (key u8, value f16) standing for the object
 * {"errors": {NAME: value, ...}}; the values are written in exact decimal, so a JSON reader gets
 * the float16 value back bit for bit (no float formatting, which would depend on the locale). */
#include <stdio.h>
#include <string.h>

#include "internal.h"

static const char *const key_names[11] = {
    NULL, "table_rmse_log", "table_mae_log", "psnr_db", "render_psnr_db", "mainnet_mapped_rmse",
    "hypernet_mapped_rmse", "refine_energy_ratio", "mapped_rmse", "check_psnr", "encoder_check_psnr"};

/* The exact decimal form of a finite float16 (at most 1 + 5 + 1 + 24 characters). */
static size_t f16_decimal(uint16_t h, char *out)
{
    uint8_t digits[40]; /* little-endian decimal digits of mant * 5^k */
    size_t nd = 0, i, len = 0;
    unsigned e = (h >> 10) & 0x1f, m = h & 0x3ffu, mant = e ? m + 1024u : m;
    int exp = (e ? (int)e : 1) - 25, k = exp < 0 ? -exp : 0;
    if (h & 0x8000u)
        out[len++] = '-';
    if (exp > 0)
        mant <<= exp; /* at most 2047 << 5: exact in unsigned */
    do {
        digits[nd++] = (uint8_t)(mant % 10);
        mant /= 10;
    } while (mant);
    for (i = 0; i < (size_t)k; i++) { /* times 5^k: value = digits / 10^k */
        unsigned carry = 0;
        size_t j;
        for (j = 0; j < nd; j++) {
            unsigned v = digits[j] * 5u + carry;
            digits[j] = (uint8_t)(v % 10);
            carry = v / 10;
        }
        while (carry) {
            digits[nd++] = (uint8_t)(carry % 10);
            carry /= 10;
        }
    }
    while (nd <= (size_t)k)
        digits[nd++] = 0;
    for (i = nd; i-- > (size_t)k;)
        out[len++] = (char)('0' + digits[i]);
    out[len++] = '.';
    {
        size_t stop = 0;
        while (stop < (size_t)k && digits[stop] == 0)
            stop++;
        if (stop == (size_t)k)
            out[len++] = '0';
        for (i = (size_t)k; i-- > stop;)
            out[len++] = (char)('0' + digits[i]);
    }
    out[len] = '\0';
    return len;
}

brdfz_result bz_compact_metadata(const bz_alloc *a, const uint8_t *items, size_t size, char **json,
                                 size_t *json_size, char *why, size_t why_size)
{
    size_t i, n = 0, cap;
    int last = -1, any = 0;
    char *out;
    *json = NULL;
    if (size == 0 || size % 3 || size > BZ_MAX_COMPACT_BYTES) {
        snprintf(why, why_size, "compact metadata is %zu bytes (a multiple of 3, 1 to 255 items)", size);
        return BRDFZ_METADATA;
    }
    for (i = 0; i < size; i += 3) {
        int key = items[i];
        uint16_t h = bz_u16(items + i + 1);
        if (key <= last) {
            snprintf(why, why_size, "compact metadata keys not in increasing order (key %d after %d)", key, last);
            return BRDFZ_METADATA;
        }
        last = key;
        if (((h >> 10) & 0x1f) == 0x1f) {
            snprintf(why, why_size, "compact metadata key %d: the value is not a finite number", key);
            return BRDFZ_METADATA;
        }
        if ((key == 1 || key == 2) && (h & 0x8000u) && (h & 0x7fffu)) {
            snprintf(why, why_size, "errors.%s: below the minimum 0", key_names[key]);
            return BRDFZ_METADATA;
        }
    }
    /* {"errors":{ + per item "NAME": (at most 24 bytes) + value (at most 32) + , }} */
    cap = 16 + (size / 3) * 64;
    out = (char *)bz_malloc(a, cap);
    if (!out)
        return BRDFZ_OUT_OF_MEMORY;
    n = (size_t)sprintf(out, "{\"errors\":{");
    for (i = 0; i < size; i += 3) {
        int key = items[i];
        if (key < 1 || key > 10)
            continue; /* a key a later minor version may define: skipped */
        n += (size_t)sprintf(out + n, "%s\"%s\":", any ? "," : "", key_names[key]);
        n += f16_decimal(bz_u16(items + i + 1), out + n);
        any = 1;
    }
    if (any)
        n += (size_t)sprintf(out + n, "}}");
    else
        n = (size_t)sprintf(out, "{}");
    *json = out;
    *json_size = n;
    return BRDFZ_OK;
}
