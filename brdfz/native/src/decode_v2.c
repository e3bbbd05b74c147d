/* The reader of format 2.x files, in the order of checks of spec section 13.3. */
#include <stdio.h>
#include <string.h>

#include "decode.h"

/* A varint (spec section 2) at data[*pos], within data[0..end). */
static brdfz_result varint(const uint8_t *data, size_t end, size_t *pos, uint32_t *value, const char *what,
                           const char *where, int32_t entry, brdfz_error *error)
{
    uint32_t v = 0;
    size_t i;
    for (i = 0; i < 4; i++) {
        uint8_t byte;
        if (*pos + i >= end)
            return FAIL(BRDFZ_TRUNCATED, entry, (int64_t)end, "truncated: %s: the data ends inside %s", where, what);
        byte = data[*pos + i];
        v |= (uint32_t)(byte & 0x7f) << (7 * i);
        if (!(byte & 0x80)) {
            if (i && byte == 0)
                return FAIL(BRDFZ_INVALID_FIELD, entry, (int64_t)*pos,
                            "%s: %s: non-minimal varint (ends with a 0x00 byte)", where, what);
            *pos += i + 1;
            *value = v;
            return BRDFZ_OK;
        }
    }
    return FAIL(BRDFZ_INVALID_FIELD, entry, (int64_t)*pos, "%s: %s: varint longer than 4 bytes", where, what);
}

static const uint8_t *model_id_key(void *ctx, int32_t index, size_t *len)
{
    *len = 16;
    return ((brdfz_archive *)ctx)->models[index].id;
}

static brdfz_result plan_latent(brdfz_archive *arc, bz_entry *e, int32_t index, brdfz_error *error)
{
    const uint8_t *body = e->body;
    size_t size = e->body_size, p = 0, need, i, esize;
    uint32_t model;
    brdfz_latent *z = &e->latent;
    brdfz_result r;
    e->kind = BRDFZ_KIND_LATENT;
    if (size < 3)
        return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: latent body size mismatch (%zu bytes, at least 3)", e->where, size);
    r = varint(body, size, &p, &model, "Model_Index", e->where, index, error);
    if (r != BRDFZ_OK)
        return r;
    if (model >= arc->n_models)
        return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: latent model index %u is not in the model table (%zu models)",
                    e->where, model, arc->n_models);
    if (size < p + 2)
        return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: latent body size mismatch (%zu bytes)", e->where, size);
    z->dim = body[p];
    z->z_dtype = body[p + 1];
    if (z->dim < 1 || z->dim > BRDFZ_MAX_LATENT_DIM)
        return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: invalid latent dimension %u (1 to 64)", e->where, z->dim);
    if (z->z_dtype != 1 && z->z_dtype != 2)
        return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: unknown latent dtype code %d", e->where, z->z_dtype);
    p += 2;
    esize = z->z_dtype == 1 ? 4 : 2;
    need = p + z->dim * esize;
    if (size < need)
        return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: latent body size mismatch (%zu bytes, fields need %zu)",
                    e->where, size, need);
    for (i = 0; i < z->dim; i++) {
        z->z[i] = esize == 4 ? bz_f32(body + p + 4 * i) : bz_f16(body + p + 2 * i);
        if (!bz_is_finite(z->z[i]))
            return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: latent holds a non-finite value (NaN or infinity)", e->where);
    }
    if (size > need) {
        int kind;
        uint32_t count, want;
        size_t end;
        if (size < need + 2)
            return FAIL(BRDFZ_INVALID_FIELD, index, -1,
                        "%s: latent body size mismatch (%zu bytes: a correction block needs at least 2)", e->where, size);
        kind = body[need];
        count = body[need + 1];
        if (kind < 1 || kind > 7)
            return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: unknown latent correction kind %d (cannot decode the entry)",
                        e->where, kind);
        want = (kind & BRDFZ_CORRECTION_GAIN_OFFSET) ? 6 : 0;
        if (count != want)
            return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: latent correction kind %d has %u values, it needs %u",
                        e->where, kind, count, want);
        end = need + 2 + 2 * (size_t)count;
        if (size < end || (size != end && !(kind & BRDFZ_CORRECTION_RESIDUAL)))
            return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: latent body size mismatch (%zu bytes, fields need %zu)",
                        e->where, size, end);
        for (i = 0; i < count; i++) {
            z->correction[i] = bz_f16(body + need + 2 + 2 * i);
            if (!bz_is_finite(z->correction[i]))
                return FAIL(BRDFZ_INVALID_FIELD, index, -1,
                            "%s: latent correction holds a non-finite value (NaN or infinity)", e->where);
        }
        z->correction_kind = kind;
        z->correction_count = count;
        /* the residual network: a kind-2 body's fields, to the end of the body */
        if (kind & BRDFZ_CORRECTION_RESIDUAL) {
            r = bz_plan_net(arc, e, index, body + end, size - end, 1, error);
            if (r != BRDFZ_OK)
                return r;
        }
    }
    memcpy(z->model_id, arc->models[model].id, 16);
    z->model_name = arc->models[model].name;
    return BRDFZ_OK;
}

brdfz_result bz_decode_v2(brdfz_archive *arc, const uint8_t *data, size_t n, brdfz_error *error)
{
    uint8_t hflags;
    uint32_t count = 0, n_models = 0, mlen = 0, i;
    size_t p = 11, block_at, header_size, pos;
    uint32_t crc;
    bz_frame block_frame;
    int block_zstd;
    size_t n_json = 0, n_spans = 0;
    uint8_t *block_text = NULL;
    bz_span *spans = NULL;
    brdfz_result r;
    char why[200];

    if (n < 18)
        return FAIL(BRDFZ_TRUNCATED, -1, (int64_t)n, "truncated file header (%zu bytes, a 2.0 header has at least 18)", n);
    hflags = data[10];
    if ((r = varint(data, n, &p, &count, "Entry_Count", "file header", -1, error)) != BRDFZ_OK ||
        (r = varint(data, n, &p, &n_models, "Model_Count", "file header", -1, error)) != BRDFZ_OK ||
        (r = varint(data, n, &p, &mlen, "Metadata_Length", "file header", -1, error)) != BRDFZ_OK)
        return r;
    if ((uint64_t)n_models * 17 > n - p)
        return FAIL(BRDFZ_TRUNCATED, -1, (int64_t)n, "truncated file header: %u models do not fit in the file", n_models);
    {
        size_t q = p;
        for (i = 0; i < n_models; i++) {
            if (q > n || n - q < 17)
                return FAIL(BRDFZ_TRUNCATED, -1, (int64_t)n, "truncated file header: model #%u of the model table", i);
            q += 17 + data[q + 16];
        }
        block_at = q;
        if (q > n || n - q < (uint64_t)mlen + 4)
            return FAIL(BRDFZ_TRUNCATED, -1, (int64_t)n, "truncated file header: it needs %llu bytes, the file has %zu",
                        (unsigned long long)q + mlen + 4, n);
        header_size = q + mlen + 4;
    }
    crc = bz_crc32(0, data, header_size - 4);
    if (bz_u32(data + header_size - 4) != crc)
        return FAIL(BRDFZ_CHECKSUM, -1, (int64_t)(header_size - 4), "file header checksum mismatch (corrupt file)");
    if (hflags & 0xF0)
        return FAIL(BRDFZ_RESERVED_BIT, -1, 10, "reserved bit set in the file header flags (0x%02x)", hflags);
    if (count > BZ_MAX_ENTRIES)
        return FAIL(BRDFZ_LIMIT, -1, 11, "entry count %u exceeds the limit %u", count, BZ_MAX_ENTRIES);
    if (n_models > BZ_MAX_MODELS)
        return FAIL(BRDFZ_LIMIT, -1, -1, "model count %u exceeds the limit %u", n_models, BZ_MAX_MODELS);
    if (mlen > BZ_MAX_BLOCK_BYTES)
        return FAIL(BRDFZ_LIMIT, -1, -1, "Metadata_Length %u exceeds the limit %llu", mlen,
                    (unsigned long long)BZ_MAX_BLOCK_BYTES);
    if ((uint64_t)count * 10 > n - header_size)
        return FAIL(BRDFZ_TRUNCATED, -1, (int64_t)n, "truncated: the header declares %u entries, %zu bytes cannot hold them",
                    count, n - header_size);

    /* the model table (counts are within their limits and fit in the file now) */
    arc->models = (bz_model_record *)bz_calloc(&arc->alloc, n_models, sizeof(bz_model_record));
    arc->entries = (bz_entry *)bz_calloc(&arc->alloc, count, sizeof(bz_entry));
    if (!arc->models || !arc->entries)
        return FAIL(BRDFZ_OUT_OF_MEMORY, -1, -1, "out of memory");
    arc->n_models = n_models;
    {
        bz_byteset ids;
        size_t q = p;
        if (bz_byteset_init(&arc->alloc, &ids, n_models, model_id_key, arc) != BRDFZ_OK)
            return FAIL(BRDFZ_OUT_OF_MEMORY, -1, -1, "out of memory");
        for (i = 0; i < n_models; i++) {
            size_t nlen = data[q + 16];
            const char *bad;
            char buf[64];
            memcpy(arc->models[i].id, data + q, 16);
            bad = bz_model_name_problem(data + q + 17, nlen, buf, sizeof buf);
            if (!bad) {
                arc->models[i].name = (char *)bz_malloc(&arc->alloc, nlen + 1);
                if (!arc->models[i].name) {
                    bz_byteset_free(&arc->alloc, &ids);
                    return FAIL(BRDFZ_OUT_OF_MEMORY, -1, -1, "out of memory");
                }
                memcpy(arc->models[i].name, data + q + 17, nlen);
                arc->models[i].name[nlen] = '\0';
            }
            if (bad || bz_byteset_insert(&ids, (int32_t)i) >= 0) {
                bz_byteset_free(&arc->alloc, &ids);
                if (bad)
                    return FAIL(BRDFZ_INVALID_FIELD, -1, (int64_t)q, "model table #%u: invalid model name: %s", i, bad);
                return FAIL(BRDFZ_INVALID_FIELD, -1, (int64_t)q, "model table #%u: duplicate model ID", i);
            }
            q += 17 + nlen;
        }
        bz_byteset_free(&arc->alloc, &ids);
    }
    block_zstd = hflags & 0x01;
    if (block_zstd) {
        if (mlen == 0)
            return FAIL(BRDFZ_METADATA, -1, 10, "invalid metadata: Metadata_Zstd is set but Metadata_Length is 0");
        r = bz_frame_header(data + block_at, mlen, "metadata block", BZ_MAX_BLOCK_BYTES, -1, &block_frame, error, -1,
                            "file header");
        if (r != BRDFZ_OK)
            return r;
        arc->decoded_total += block_frame.content_size;
    }

    /* ---- pass 1: entry records */
    if (bz_byteset_init(&arc->alloc, &arc->names, count, bz_name_key, arc) != BRDFZ_OK ||
        bz_byteset_init(&arc->alloc, &arc->digests, count, bz_digest_key, arc) != BRDFZ_OK)
        return FAIL(BRDFZ_OUT_OF_MEMORY, -1, -1, "out of memory");
    pos = header_size;
    for (i = 0; i < count; i++) {
        bz_entry *e = &arc->entries[i];
        uint32_t nlen, clen, blen;
        size_t q, end;
        char where[64];
        arc->n_entries = i + 1;
        e->offset = pos;
        snprintf(where, sizeof where, "entry #%u (byte %zu)", i, pos);
        if (n - pos < 5)
            return FAIL(BRDFZ_TRUNCATED, (int32_t)i, (int64_t)n,
                        "truncated: %s: entry header needs at least 5 bytes, %zu left", where, n - pos);
        e->kind_code = data[pos];
        e->flags = data[pos + 1];
        q = pos + 2;
        if ((r = varint(data, n, &q, &nlen, "Name_Length", where, (int32_t)i, error)) != BRDFZ_OK ||
            (r = varint(data, n, &q, &clen, "Metadata_Length", where, (int32_t)i, error)) != BRDFZ_OK ||
            (r = varint(data, n, &q, &blen, "Body_Length", where, (int32_t)i, error)) != BRDFZ_OK)
            return r;
        if (nlen < 1 || nlen > BZ_MAX_NAME_BYTES)
            return FAIL(BRDFZ_INVALID_FIELD, (int32_t)i, (int64_t)pos + 2,
                        "%s: invalid entry name: Name_Length is %u (1 to 255)", where, nlen);
        if (clen > BZ_MAX_COMPACT_BYTES)
            return FAIL(BRDFZ_LIMIT, (int32_t)i, -1, "%s: Metadata_Length %u exceeds the limit %u", where, clen,
                        BZ_MAX_COMPACT_BYTES);
        if (blen > BZ_MAX_BODY_BYTES)
            return FAIL(BRDFZ_LIMIT, (int32_t)i, -1, "%s: Body_Length %u exceeds the limit %llu", where, blen,
                        (unsigned long long)BZ_MAX_BODY_BYTES);
        if ((uint64_t)nlen + clen + blen + 4 > n - q)
            return FAIL(BRDFZ_TRUNCATED, (int32_t)i, (int64_t)n, "truncated: %s needs %llu bytes, %zu left", where,
                        (unsigned long long)(q - pos) + nlen + clen + blen + 4, n - pos);
        end = q + nlen + clen + blen;
        crc = bz_crc32(crc, data + pos, end - pos);
        if (bz_u32(data + end) != crc)
            return FAIL(BRDFZ_CHECKSUM, (int32_t)i, (int64_t)end, "%s: entry checksum mismatch (corrupt file)", where);
        if (e->flags & 0xF0)
            return FAIL(BRDFZ_RESERVED_BIT, (int32_t)i, (int64_t)pos + 1, "%s: reserved bit set in the entry flags (0x%02x)",
                        where, e->flags);
        if ((r = bz_take_name(arc, e, (int32_t)i, data + q, nlen, where, error)) != BRDFZ_OK)
            return r;
        snprintf(e->where, sizeof e->where, "entry #%u '%s' (byte %zu)", i, e->name, pos);
        e->record_bytes = end + 4 - pos;
        e->meta = data + q + nlen;
        e->meta_size = clen;
        e->body = data + q + nlen + clen;
        e->body_size = blen;
        if ((e->flags & 0x02) && (e->flags & 0x04))
            return FAIL(BRDFZ_METADATA, (int32_t)i, -1,
                        "%s: invalid metadata: both the compact and the JSON metadata flags are set", e->where);
        if (!!(e->flags & 0x02) != !!clen)
            return FAIL(BRDFZ_METADATA, (int32_t)i, -1,
                        "%s: invalid metadata: Metadata_Length is %u but the compact metadata flag is %s", e->where,
                        clen, (e->flags & 0x02) ? "set" : "clear");
        e->meta_form = (e->flags & 0x02) ? META_COMPACT : (e->flags & 0x04) ? META_BLOCK : META_NONE;
        if (e->meta_form == META_BLOCK)
            e->json_slot = n_json++;
        r = e->kind_code == BRDFZ_KIND_LATENT ? plan_latent(arc, e, (int32_t)i, error) : bz_plan_body(arc, e, (int32_t)i, error);
        if (r != BRDFZ_OK)
            return r;
        if (e->has_body_frame)
            arc->decoded_total += e->body_frame.content_size;
        pos = end + 4;
    }
    r = bz_plan_end(arc, pos, n, error);
    if (r != BRDFZ_OK)
        return r;

    /* ---- pass 2: the metadata block, then each entry's contents */
    if (mlen) {
        size_t text_size = block_zstd ? (size_t)block_frame.content_size : mlen;
        block_text = (uint8_t *)bz_malloc(&arc->alloc, text_size);
        if (!block_text)
            return FAIL(BRDFZ_OUT_OF_MEMORY, -1, -1, "out of memory");
        if (block_zstd)
            r = bz_frame_decompress(arc->dctx, &block_frame, block_text, error, -1, "file header");
        else
            memcpy(block_text, data + block_at, mlen);
        if (r == BRDFZ_OK) {
            r = bz_json_metadata(&arc->alloc, block_text, text_size, 1, &spans, &n_spans, why, sizeof why);
            if (r == BRDFZ_METADATA)
                FAIL(r, -1, (int64_t)block_at, "file header: invalid metadata block: %s", why);
            else if (r == BRDFZ_OUT_OF_MEMORY)
                FAIL(r, -1, -1, "out of memory");
        }
        if (r != BRDFZ_OK) {
            bz_free(&arc->alloc, block_text);
            return r;
        }
    }
    if (n_spans != n_json) {
        bz_free(&arc->alloc, block_text);
        bz_free(&arc->alloc, spans);
        return FAIL(BRDFZ_METADATA, -1, -1, "file header: invalid metadata block: it holds %zu objects, %zu entries take theirs from it",
                    n_spans, n_json);
    }
    r = BRDFZ_OK;
    for (i = 0; i < count && r == BRDFZ_OK; i++) {
        bz_entry *e = &arc->entries[i];
        if (e->meta_form == META_COMPACT) {
            char *json;
            size_t len;
            r = bz_compact_metadata(&arc->alloc, e->meta, e->meta_size, &json, &len, why, sizeof why);
            if (r == BRDFZ_OK) {
                e->metadata = json;
                e->metadata_len = len;
            } else if (r == BRDFZ_METADATA) {
                FAIL(r, (int32_t)i, -1, "%s: invalid compact metadata: %s", e->where, why);
            } else {
                FAIL(r, (int32_t)i, -1, "out of memory");
            }
        } else if (e->meta_form == META_BLOCK) {
            const bz_span *s = &spans[e->json_slot];
            r = bz_set_metadata(arc, e, (const char *)block_text + s->start, s->end - s->start, error);
        }
        if (r == BRDFZ_OK) {
            uint8_t *contents;
            r = bz_inflate_body(arc, e, (int32_t)i, &contents, error);
            if (r == BRDFZ_OK)
                r = bz_use_body(arc, e, (int32_t)i, contents, error);
        }
    }
    bz_free(&arc->alloc, block_text);
    bz_free(&arc->alloc, spans);
    return r;
}
