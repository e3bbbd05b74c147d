/* The reader of format 1.x files (spec appendix A): fixed-size records, metadata in each entry. */
#include <stdio.h>
#include <string.h>

#include "decode.h"

static brdfz_result plan_latent_v1(bz_entry *e, int32_t index, brdfz_archive *arc, brdfz_error *error)
{
    const uint8_t *body = e->body;
    size_t size = e->body_size, need, i;
    uint32_t d, m;
    brdfz_latent *z = &e->latent;
    char buf[64];
    const char *bad;
    e->kind = BRDFZ_KIND_LATENT;
    if (size < 34)
        return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: latent body size mismatch (%zu bytes, at least 34)", e->where, size);
    d = body[0];
    m = body[1];
    if (d < 1 || d > BRDFZ_MAX_LATENT_DIM)
        return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: invalid latent dimension %u (1 to 64)", e->where, d);
    need = 34 + (size_t)m + 4 * (size_t)d;
    if (size != need)
        return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: latent body size mismatch (%zu bytes, fields need %zu)",
                    e->where, size, need);
    bad = m == 0 ? "0 bytes long (1 to 255 allowed)" : bz_model_name_problem(body + 34, m, buf, sizeof buf);
    if (bad)
        return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: invalid model name: %s", e->where, bad);
    z->dim = d;
    z->z_dtype = 1;
    for (i = 0; i < d; i++) {
        z->z[i] = bz_f32(body + 34 + m + 4 * i);
        if (!bz_is_finite(z->z[i]))
            return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: latent holds a non-finite value (NaN or infinity)", e->where);
    }
    z->has_model_sha256 = 1;
    memcpy(z->model_sha256, body + 2, 32);
    memcpy(z->model_id, body + 2, 16);
    e->latent_model_name = (char *)bz_malloc(&arc->alloc, m + 1);
    if (!e->latent_model_name)
        return FAIL(BRDFZ_OUT_OF_MEMORY, index, -1, "out of memory");
    memcpy(e->latent_model_name, body + 34, m);
    e->latent_model_name[m] = '\0';
    z->model_name = e->latent_model_name;
    return BRDFZ_OK;
}

brdfz_result bz_decode_v1(brdfz_archive *arc, const uint8_t *data, size_t n, brdfz_error *error)
{
    uint32_t crc, count, i;
    uint16_t hflags;
    size_t pos;
    brdfz_result r;
    char why[200];

    if (n < 20)
        return FAIL(BRDFZ_TRUNCATED, -1, (int64_t)n, "truncated file header (%zu of 20 bytes)", n);
    crc = bz_crc32(0, data, 16);
    if (bz_u32(data + 16) != crc)
        return FAIL(BRDFZ_CHECKSUM, -1, 16, "file header checksum mismatch (corrupt file)");
    hflags = bz_u16(data + 10);
    if (hflags & 0xFF00u)
        return FAIL(BRDFZ_RESERVED_BIT, -1, 10, "reserved bit set in the file header flags (0x%04x)", hflags);
    count = bz_u32(data + 12);
    if (count > BZ_MAX_ENTRIES)
        return FAIL(BRDFZ_LIMIT, -1, 12, "entry count %u exceeds the limit %u", count, BZ_MAX_ENTRIES);
    if ((uint64_t)count * 16 > n - 20)
        return FAIL(BRDFZ_TRUNCATED, -1, (int64_t)n, "truncated: the header declares %u entries, %zu bytes cannot hold them",
                    count, n - 20);
    arc->entries = (bz_entry *)bz_calloc(&arc->alloc, count, sizeof(bz_entry));
    if (!arc->entries || bz_byteset_init(&arc->alloc, &arc->names, count, bz_name_key, arc) != BRDFZ_OK ||
        bz_byteset_init(&arc->alloc, &arc->digests, count, bz_digest_key, arc) != BRDFZ_OK)
        return FAIL(BRDFZ_OUT_OF_MEMORY, -1, -1, "out of memory");

    /* ---- pass 1: structure */
    pos = 20;
    for (i = 0; i < count; i++) {
        bz_entry *e = &arc->entries[i];
        uint32_t nlen, mlen, blen;
        size_t end;
        char where[64];
        arc->n_entries = i + 1;
        e->offset = pos;
        snprintf(where, sizeof where, "entry #%u (byte %zu)", i, pos);
        if (n - pos < 11)
            return FAIL(BRDFZ_TRUNCATED, (int32_t)i, (int64_t)n, "truncated: %s: entry header needs 11 bytes, %zu left",
                        where, n - pos);
        e->kind_code = data[pos];
        e->flags = data[pos + 1];
        nlen = data[pos + 2];
        mlen = bz_u32(data + pos + 3);
        blen = bz_u32(data + pos + 7);
        if (nlen == 0)
            return FAIL(BRDFZ_INVALID_FIELD, (int32_t)i, (int64_t)pos + 2, "%s: invalid entry name: Name_Length is 0", where);
        if (mlen > BZ_MAX_V1_METADATA_BYTES)
            return FAIL(BRDFZ_LIMIT, (int32_t)i, (int64_t)pos + 3, "%s: Metadata_Length %u exceeds the limit %u", where,
                        mlen, BZ_MAX_V1_METADATA_BYTES);
        if (blen > BZ_MAX_BODY_BYTES)
            return FAIL(BRDFZ_LIMIT, (int32_t)i, (int64_t)pos + 7, "%s: Body_Length %u exceeds the limit %llu", where,
                        blen, (unsigned long long)BZ_MAX_BODY_BYTES);
        if (15 + (uint64_t)nlen + mlen + blen > n - pos)
            return FAIL(BRDFZ_TRUNCATED, (int32_t)i, (int64_t)n, "truncated: %s needs %llu bytes, %zu left", where,
                        15 + (unsigned long long)nlen + mlen + blen, n - pos);
        end = pos + 11 + nlen + mlen + blen;
        crc = bz_crc32(crc, data + pos, end - pos);
        if (bz_u32(data + end) != crc)
            return FAIL(BRDFZ_CHECKSUM, (int32_t)i, (int64_t)end, "%s: entry checksum mismatch (corrupt file)", where);
        if (e->flags & 0xF0)
            return FAIL(BRDFZ_RESERVED_BIT, (int32_t)i, (int64_t)pos + 1, "%s: reserved bit set in the entry flags (0x%02x)",
                        where, e->flags);
        if ((r = bz_take_name(arc, e, (int32_t)i, data + pos + 11, nlen, where, error)) != BRDFZ_OK)
            return r;
        snprintf(e->where, sizeof e->where, "entry #%u '%s' (byte %zu)", i, e->name, pos);
        e->record_bytes = end + 4 - pos;
        e->meta = data + pos + 11 + nlen;
        e->meta_size = mlen;
        e->body = e->meta + mlen;
        e->body_size = blen;
        if (e->flags & 0x02) {
            if (mlen == 0)
                return FAIL(BRDFZ_METADATA, (int32_t)i, -1, "%s: invalid metadata: Metadata_Zstd is set but Metadata_Length is 0",
                            e->where);
            r = bz_frame_header(e->meta, mlen, "metadata", BZ_MAX_V1_METADATA_BYTES, -1, &e->meta_frame, error,
                                (int32_t)i, e->where);
            if (r != BRDFZ_OK)
                return r;
            arc->decoded_total += e->meta_frame.content_size;
            e->meta_form = META_ZSTD;
        } else {
            e->meta_form = mlen ? META_JSON : META_NONE;
        }
        r = e->kind_code == BRDFZ_KIND_LATENT ? plan_latent_v1(e, (int32_t)i, arc, error) : bz_plan_body(arc, e, (int32_t)i, error);
        if (r != BRDFZ_OK)
            return r;
        if (e->has_body_frame)
            arc->decoded_total += e->body_frame.content_size;
        pos = end + 4;
    }
    r = bz_plan_end(arc, pos, n, error);
    if (r != BRDFZ_OK)
        return r;

    /* ---- pass 2: each entry's frames (the metadata frame first), then its metadata, then the
     * body's contents (appendix A, step 9) */
    for (i = 0; i < count; i++) {
        bz_entry *e = &arc->entries[i];
        const uint8_t *text = e->meta;
        size_t size = e->meta_size;
        uint8_t *plain = NULL, *contents = NULL;
        r = BRDFZ_OK;
        if (e->meta_form == META_ZSTD) {
            size = (size_t)e->meta_frame.content_size;
            plain = (uint8_t *)bz_malloc(&arc->alloc, size);
            if (!plain)
                return FAIL(BRDFZ_OUT_OF_MEMORY, (int32_t)i, -1, "out of memory");
            r = bz_frame_decompress(arc->dctx, &e->meta_frame, plain, error, (int32_t)i, e->where);
            text = plain;
        }
        if (r == BRDFZ_OK)
            r = bz_inflate_body(arc, e, (int32_t)i, &contents, error);
        if (r == BRDFZ_OK && e->meta_form != META_NONE) {
            r = bz_json_metadata(&arc->alloc, text, size, 0, NULL, NULL, why, sizeof why);
            if (r == BRDFZ_METADATA)
                FAIL(r, (int32_t)i, -1, "%s: invalid metadata: %s", e->where, why);
            else if (r == BRDFZ_OUT_OF_MEMORY)
                FAIL(r, (int32_t)i, -1, "out of memory");
            else
                r = bz_set_metadata(arc, e, (const char *)text, size, error);
        }
        bz_free(&arc->alloc, plain);
        if (r == BRDFZ_OK)
            r = bz_use_body(arc, e, (int32_t)i, contents, error);
        else
            bz_free(&arc->alloc, contents);
        if (r != BRDFZ_OK)
            return r;
    }
    return BRDFZ_OK;
}
