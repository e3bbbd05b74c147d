/* zstd frames (spec section 8): the frame header is parsed here from RFC 8878 and checked before
 * anything is decompressed; decompression goes through libzstd's stable API with the output
 * capped at the declared Frame_Content_Size. */
#include <zstd.h>

#include "internal.h"

#define MSG(code, ...) bz_fail(error, code, entry, -1, __VA_ARGS__)

brdfz_result bz_frame_header(const uint8_t *src, size_t size, const char *what, uint64_t limit,
                             int64_t expected, bz_frame *out, brdfz_error *error, int32_t entry,
                             const char *where)
{
    static const size_t did_sizes[4] = {0, 1, 2, 4};
    uint8_t fhd;
    int fcs_flag, single, checksum;
    size_t did_size, fcs_size, need, p;
    uint64_t window = 0, fcs = 0, dict = 0;
    size_t i;

    if (size < 4 || src[0] != 0x28 || src[1] != 0xB5 || src[2] != 0x2F || src[3] != 0xFD)
        return MSG(BRDFZ_COMPRESSION, "%s: %s is not a zstd frame (bad frame magic)", where, what);
    if (size < 5)
        return MSG(BRDFZ_COMPRESSION, "%s: %s: invalid zstd frame header (cut off)", where, what);
    fhd = src[4];
    fcs_flag = fhd >> 6;
    single = (fhd >> 5) & 1;
    checksum = (fhd >> 2) & 1;
    if (fhd & 0x08)
        return MSG(BRDFZ_COMPRESSION, "%s: %s: invalid zstd frame header (reserved bit set)", where, what);
    did_size = did_sizes[fhd & 3];
    fcs_size = fcs_flag == 0 ? (size_t)single : (size_t)1 << fcs_flag;
    need = 5 + (single ? 0 : 1) + did_size + fcs_size;
    if (size < need)
        return MSG(BRDFZ_COMPRESSION, "%s: %s: invalid zstd frame header (cut off)", where, what);
    p = 5;
    if (!single) {
        unsigned wlog = 10u + (src[p] >> 3);
        uint64_t base;
        if (wlog > 31)
            return MSG(BRDFZ_COMPRESSION, "%s: %s: invalid zstd frame header (window too large)", where, what);
        base = (uint64_t)1 << wlog;
        window = base + (base / 8) * (src[p] & 7u);
        p++;
    }
    for (i = 0; i < did_size; i++)
        dict |= (uint64_t)src[p + i] << (8 * i);
    p += did_size;
    for (i = 0; i < fcs_size; i++)
        fcs |= (uint64_t)src[p + i] << (8 * i);
    if (fcs_size == 2)
        fcs += 256;
    if (fcs_size == 0 || fcs == UINT64_MAX) /* UINT64_MAX is zstd's "unknown" */
        return MSG(BRDFZ_COMPRESSION, "%s: %s: zstd frame lacks Frame_Content_Size", where, what);
    if (single)
        window = fcs;
    if (!checksum)
        return MSG(BRDFZ_COMPRESSION, "%s: %s: zstd frame lacks Content_Checksum", where, what);
    if (dict)
        return MSG(BRDFZ_COMPRESSION, "%s: %s: zstd frame needs a dictionary (%llu)", where, what,
                   (unsigned long long)dict);
    if (window > BZ_MAX_WINDOW)
        return MSG(BRDFZ_LIMIT, "%s: %s: zstd Window_Size %llu exceeds the limit %llu", where, what,
                   (unsigned long long)window, (unsigned long long)BZ_MAX_WINDOW);
    if (fcs > limit)
        return MSG(BRDFZ_LIMIT, "%s: %s: declared size %llu exceeds the limit %llu", where, what,
                   (unsigned long long)fcs, (unsigned long long)limit);
    if (expected >= 0 && fcs != (uint64_t)expected)
        return MSG(BRDFZ_INVALID_FIELD, "%s: %s size mismatch: zstd frame declares %llu bytes, the entry needs %lld",
                   where, what, (unsigned long long)fcs, (long long)expected);
    out->src = src;
    out->size = size;
    out->content_size = fcs;
    out->what = what;
    return BRDFZ_OK;
}

brdfz_result bz_frame_decompress(void *dctx, const bz_frame *frame, uint8_t *dst, brdfz_error *error,
                                 int32_t entry, const char *where)
{
    uint8_t dummy;
    size_t frame_size = ZSTD_findFrameCompressedSize(frame->src, frame->size), got;
    if (ZSTD_isError(frame_size))
        return MSG(BRDFZ_COMPRESSION, "%s: %s: corrupt or truncated zstd frame (%s)", where, frame->what,
                   ZSTD_getErrorName(frame_size));
    got = ZSTD_decompressDCtx((ZSTD_DCtx *)dctx, frame->content_size ? dst : &dummy,
                              (size_t)frame->content_size, frame->src, frame_size);
    if (ZSTD_isError(got))
        return MSG(BRDFZ_COMPRESSION, "%s: %s: corrupt zstd frame (%s)", where, frame->what, ZSTD_getErrorName(got));
    if (got != frame->content_size)
        return MSG(BRDFZ_COMPRESSION, "%s: %s: zstd frame decoded to %zu bytes, declares %llu", where, frame->what,
                   got, (unsigned long long)frame->content_size);
    if (frame_size < frame->size)
        return MSG(BRDFZ_TRAILING_DATA, "%s: %s: %zu trailing bytes after the zstd frame", where, frame->what,
                   frame->size - frame_size);
    return BRDFZ_OK;
}
