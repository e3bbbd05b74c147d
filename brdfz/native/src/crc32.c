/* CRC-32 of ISO-HDLC (zlib, PNG): reflected polynomial 0xEDB88320, one table lookup per byte. */
#include "internal.h"

/* The table is a constant expanded by the preprocessor: no generator step in the build and no
 * table filled at run time (which would be global mutable state). */
#define P 0xEDB88320u
#define S1(c) (((c) & 1u) ? ((c) >> 1) ^ P : (c) >> 1)
#define S2(c) S1(S1(c))
#define S4(c) S2(S2(c))
#define S8(c) S4(S4(c))
#define R(i) S8((uint32_t)(i))
#define R4(i) R(i), R(i + 1), R(i + 2), R(i + 3)
#define R16(i) R4(i), R4(i + 4), R4(i + 8), R4(i + 12)
#define R64(i) R16(i), R16(i + 16), R16(i + 32), R16(i + 48)

static const uint32_t table[256] = {R64(0), R64(64), R64(128), R64(192)};

uint32_t bz_crc32(uint32_t crc, const uint8_t *data, size_t size)
{
    uint32_t c = crc ^ 0xFFFFFFFFu;
    size_t i;
    for (i = 0; i < size; i++)
        c = table[(c ^ data[i]) & 0xffu] ^ (c >> 8);
    return c ^ 0xFFFFFFFFu;
}
