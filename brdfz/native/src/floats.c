/* Little-endian float32 and float16 fields, converted exactly. */
#include <string.h>

#include "internal.h"

float bz_f32(const uint8_t *p)
{
    uint32_t u = bz_u32(p);
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

float bz_f16(const uint8_t *p)
{
    uint32_t h = bz_u16(p), sign = (h & 0x8000u) << 16, exp = (h >> 10) & 0x1f, mant = h & 0x3ffu, u;
    float f;
    if (exp == 0x1f) {
        u = sign | 0x7f800000u | (mant << 13); /* infinity or NaN (payload kept) */
    } else if (exp) {
        u = sign | ((exp + 112) << 23) | (mant << 13);
    } else if (mant) {
        /* subnormal: normalise into float32's wider exponent range */
        int e = -1;
        do {
            mant <<= 1;
            e++;
        } while (!(mant & 0x400u));
        u = sign | ((uint32_t)(112 - e) << 23) | ((mant & 0x3ffu) << 13);
    } else {
        u = sign;
    }
    memcpy(&f, &u, sizeof f);
    return f;
}

int bz_is_finite(float v)
{
    uint32_t u;
    memcpy(&u, &v, sizeof u);
    return (u & 0x7f800000u) != 0x7f800000u;
}
