/* Entry names and the kinds' bodies, common to both major versions: pass 1 checks the fixed fields
 * and frame headers, pass 2 decompresses and checks the contents (spec 13.3 steps 8.7-8.9, 10). */
#include <string.h>

#include "archive_internal.h"

const uint8_t *bz_name_key(void *ctx, int32_t index, size_t *len)
{
    const bz_entry *e = &((brdfz_archive *)ctx)->entries[index];
    *len = e->name_len;
    return (const uint8_t *)e->name;
}

const uint8_t *bz_digest_key(void *ctx, int32_t index, size_t *len)
{
    *len = 32;
    return ((brdfz_archive *)ctx)->entries[index].sha256;
}

brdfz_result bz_take_name(brdfz_archive *arc, bz_entry *e, int32_t index, const uint8_t *name, size_t len,
                          const char *where, brdfz_error *error)
{
    char buf[64];
    const char *why = bz_name_problem(name, len, buf, sizeof buf);
    int32_t i;
    if (why)
        return FAIL(BRDFZ_INVALID_FIELD, index, (int64_t)e->offset, "%s: invalid entry name: %s", where, why);
    e->name = (char *)bz_malloc(&arc->alloc, len + 1);
    if (!e->name)
        return FAIL(BRDFZ_OUT_OF_MEMORY, index, -1, "out of memory");
    memcpy(e->name, name, len);
    e->name[len] = '\0';
    e->name_len = len;
    i = bz_byteset_insert(&arc->names, index);
    if (i >= 0)
        return FAIL(BRDFZ_INVALID_FIELD, index, (int64_t)e->offset, "%s: duplicate entry name '%s'", where, e->name);
    return BRDFZ_OK;
}

brdfz_result bz_plan_net(brdfz_archive *arc, bz_entry *e, int32_t index, const uint8_t *fields, size_t size,
                         int residual, brdfz_error *error)
{
    size_t head;
    brdfz_result r = bz_mainnet_plan(fields, size, arc->major, residual, &e->net, &head, &e->payload_size, error,
                                     index, e->where);
    if (r != BRDFZ_OK)
        return r;
    r = bz_frame_header(fields + head, size - head, residual ? "residual payload" : "mainnet payload", BZ_MAX_PAYLOAD,
                        (int64_t)e->payload_size, &e->body_frame, error, index, e->where);
    if (r != BRDFZ_OK)
        return r;
    e->has_body_frame = 1;
    return BRDFZ_OK;
}

brdfz_result bz_plan_body(brdfz_archive *arc, bz_entry *e, int32_t index, brdfz_error *error)
{
    const uint8_t *body = e->body;
    size_t size = e->body_size;
    brdfz_result r;
    if (e->kind_code == BRDFZ_KIND_MAINNET) {
        e->kind = BRDFZ_KIND_MAINNET;
        return bz_plan_net(arc, e, index, body, size, 0, error);
    }
    if (e->kind_code == BRDFZ_KIND_MODEL) {
        e->kind = BRDFZ_KIND_MODEL;
        if (size < 33)
            return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: model body size mismatch (%zu bytes)", e->where, size);
        if (body[0] != 1)
            return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: unsupported model format %d", e->where, body[0]);
        memcpy(e->sha256, body + 1, 32);
        r = bz_frame_header(body + 33, size - 33, "model", BZ_MAX_MODEL_BYTES, -1, &e->body_frame, error, index,
                            e->where);
        if (r != BRDFZ_OK)
            return r;
        e->has_body_frame = 1;
        return BRDFZ_OK;
    }
    if (e->kind_code == 0)
        return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: invalid entry kind 0", e->where);
    if (!(e->flags & 0x01))
        return FAIL(BRDFZ_UNKNOWN_KIND, index, -1, "%s: unknown entry kind %d without the Optional flag (cannot skip it)",
                    e->where, e->kind_code);
    e->kind = BRDFZ_KIND_UNKNOWN;
    return BRDFZ_OK;
}

brdfz_result bz_inflate_body(brdfz_archive *arc, bz_entry *e, int32_t index, uint8_t **out, brdfz_error *error)
{
    brdfz_result r;
    *out = NULL;
    if (!e->has_body_frame)
        return BRDFZ_OK;
    *out = (uint8_t *)bz_malloc(&arc->alloc, (size_t)e->body_frame.content_size);
    if (!*out)
        return FAIL(BRDFZ_OUT_OF_MEMORY, index, -1, "%s: out of memory", e->where);
    r = bz_frame_decompress(arc->dctx, &e->body_frame, *out, error, index, e->where);
    if (r != BRDFZ_OK) {
        bz_free(&arc->alloc, *out);
        *out = NULL;
    }
    return r;
}

brdfz_result bz_use_body(brdfz_archive *arc, bz_entry *e, int32_t index, uint8_t *out, brdfz_error *error)
{
    brdfz_result r;
    if (!e->has_body_frame)
        return BRDFZ_OK;
    if (e->kind == BRDFZ_KIND_MAINNET || e->kind == BRDFZ_KIND_LATENT) { /* a latent's frame: its residual */
        r = bz_mainnet_load(&arc->alloc, &e->net, out, (size_t)e->body_frame.content_size, error, index, e->where);
        bz_free(&arc->alloc, out);
        return r;
    }
    /* a model: the entry keeps the bytes */
    e->model = out;
    e->model_size = (size_t)e->body_frame.content_size;
    if (e->model_size == 0)
        return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: embedded model is empty", e->where);
    {
        uint8_t digest[32];
        int32_t i;
        bz_sha256(out, e->model_size, digest);
        if (memcmp(digest, e->sha256, 32) != 0)
            return FAIL(BRDFZ_MODEL_HASH, index, -1,
                        "%s: model hash mismatch (the embedded model is not the one its SHA-256 names)", e->where);
        i = bz_byteset_insert(&arc->digests, index);
        if (i >= 0)
            return FAIL(BRDFZ_INVALID_FIELD, index, -1, "%s: duplicate embedded model (same SHA-256 as '%s')",
                        e->where, arc->entries[i].name);
    }
    return BRDFZ_OK;
}

brdfz_result bz_set_metadata(brdfz_archive *arc, bz_entry *e, const char *text, size_t len, brdfz_error *error)
{
    e->metadata = (char *)bz_malloc(&arc->alloc, len + 1);
    if (!e->metadata)
        return FAIL(BRDFZ_OUT_OF_MEMORY, -1, -1, "out of memory");
    memcpy(e->metadata, text, len);
    e->metadata[len] = '\0';
    e->metadata_len = len;
    return BRDFZ_OK;
}

brdfz_result bz_plan_end(const brdfz_archive *arc, size_t pos, size_t n, brdfz_error *error)
{
    if (pos != n)
        return FAIL(BRDFZ_TRAILING_DATA, -1, (int64_t)pos, "%zu trailing bytes after the last entry (byte %zu)", n - pos, pos);
    if (arc->decoded_total > BZ_MAX_DECODED_TOTAL)
        return FAIL(BRDFZ_LIMIT, -1, -1, "zstd frames declare %llu bytes in all, the limit is %llu",
                    (unsigned long long)arc->decoded_total, (unsigned long long)BZ_MAX_DECODED_TOTAL);
    return BRDFZ_OK;
}
