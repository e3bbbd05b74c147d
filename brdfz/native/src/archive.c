/* Opening, closing and reading an archive: the public entry points over the two decoders. */
#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <zstd.h>

#include "decode.h"

static const uint8_t MAGIC[8] = {0x9E, 0x42, 0x52, 0x5A, 0x0D, 0x0A, 0x1A, 0x0A};

void brdfz_close(brdfz_archive *arc)
{
    size_t i;
    bz_alloc a;
    if (!arc)
        return;
    a = arc->alloc;
    for (i = 0; i < arc->n_entries; i++) {
        bz_entry *e = &arc->entries[i];
        bz_free(&a, e->name);
        bz_free(&a, e->metadata);
        bz_free(&a, e->latent_model_name);
        bz_free(&a, e->model);
        bz_mainnet_release(&a, &e->net);
    }
    for (i = 0; i < arc->n_models; i++)
        bz_free(&a, arc->models[i].name);
    bz_free(&a, arc->models);
    bz_free(&a, arc->entries);
    bz_byteset_free(&a, &arc->names);
    bz_byteset_free(&a, &arc->digests);
    if (arc->dctx)
        ZSTD_freeDCtx((ZSTD_DCtx *)arc->dctx);
    bz_free(&a, arc);
}

/* Every latent entry of a model gets one name (the model table's in 2.0; in 1.x the first
 * non-empty name among the entries of that model ID) and the embedded model that decodes it. */
static void link_latents(brdfz_archive *arc)
{
    size_t i, j;
    for (i = 0; i < arc->n_entries; i++) {
        brdfz_latent *z = &arc->entries[i].latent;
        if (arc->entries[i].kind != BRDFZ_KIND_LATENT)
            continue;
        z->model_entry = -1;
        for (j = 0; j < arc->n_entries; j++) {
            const bz_entry *m = &arc->entries[j];
            if (m->kind == BRDFZ_KIND_MODEL &&
                memcmp(m->sha256, z->has_model_sha256 ? z->model_sha256 : z->model_id, z->has_model_sha256 ? 32 : 16) == 0) {
                z->model_entry = (int64_t)j;
                break;
            }
        }
        if (arc->major == 1) {
            for (j = 0; j < i; j++) {
                const brdfz_latent *o = &arc->entries[j].latent;
                if (arc->entries[j].kind == BRDFZ_KIND_LATENT && memcmp(o->model_id, z->model_id, 16) == 0 &&
                    o->model_name[0]) {
                    z->model_name = o->model_name;
                    break;
                }
            }
        }
    }
}

brdfz_result brdfz_open_memory(const void *data, size_t size, const brdfz_options *options, brdfz_archive **out,
                               brdfz_error *error)
{
    const uint8_t *d = (const uint8_t *)data;
    brdfz_archive *arc;
    bz_alloc a;
    brdfz_result r;
    size_t k = size < 8 ? size : 8;
    bz_ok(error);
    if (!out || (!data && size))
        return FAIL(BRDFZ_BAD_ARGUMENT, -1, -1, "brdfz_open_memory: NULL argument");
    *out = NULL;
    if ((uint64_t)size > BZ_MAX_FILE_SIZE)
        return FAIL(BRDFZ_LIMIT, -1, -1, "file is %zu bytes, the limit is %llu", size, (unsigned long long)BZ_MAX_FILE_SIZE);
    if (memcmp(d, MAGIC, k) != 0)
        return FAIL(BRDFZ_BAD_MAGIC, -1, 0, "not a brdfz archive (bad magic number)");
    if (size < 10)
        return FAIL(BRDFZ_TRUNCATED, -1, (int64_t)size, "truncated file header (%zu bytes)", size);
    if (d[8] != 1 && d[8] != 2)
        return FAIL(BRDFZ_UNSUPPORTED_VERSION, -1, 8,
                    "unsupported version %d.%d (this reader reads versions 1.x and 2.x)", d[8], d[9]);
    bz_alloc_init(&a, options);
    arc = (brdfz_archive *)bz_calloc(&a, 1, sizeof *arc);
    if (!arc)
        return FAIL(BRDFZ_OUT_OF_MEMORY, -1, -1, "out of memory");
    arc->alloc = a;
    arc->major = d[8];
    arc->minor = d[9];
    arc->dctx = ZSTD_createDCtx();
    if (!arc->dctx) {
        brdfz_close(arc);
        return FAIL(BRDFZ_OUT_OF_MEMORY, -1, -1, "out of memory (zstd context)");
    }
    ZSTD_DCtx_setParameter((ZSTD_DCtx *)arc->dctx, ZSTD_d_windowLogMax, 27);
    r = arc->major == 2 ? bz_decode_v2(arc, d, size, error) : bz_decode_v1(arc, d, size, error);
    /* what only opening needs */
    bz_byteset_free(&arc->alloc, &arc->names);
    bz_byteset_free(&arc->alloc, &arc->digests);
    ZSTD_freeDCtx((ZSTD_DCtx *)arc->dctx);
    arc->dctx = NULL;
    if (r != BRDFZ_OK) {
        brdfz_close(arc);
        return r;
    }
    link_latents(arc);
    *out = arc;
    return bz_ok(error);
}

static brdfz_result read_error(int err, brdfz_error *error)
{
#ifdef EISDIR
    if (err == EISDIR)
        return FAIL(BRDFZ_IO, -1, -1, "is a directory, not a file");
#endif
    (void)err;
    return FAIL(BRDFZ_IO, -1, -1, "cannot read the file");
}

/* Reads all of f into a buffer allocated with `a`, at most BZ_MAX_FILE_SIZE bytes. The size that
 * fseek/ftell give is only a first guess: a pipe has none, a directory reports a huge one (and
 * fails at the first read, with EISDIR), and a file may grow while it is read. */
static brdfz_result read_all(FILE *f, const bz_alloc *a, uint8_t **out, size_t *size, brdfz_error *error)
{
    long hint = -1;
    size_t cap = 65536, len = 0;
    uint8_t *buf;
    if (fseek(f, 0, SEEK_END) == 0) {
        hint = ftell(f);
        if (fseek(f, 0, SEEK_SET) != 0)
            return FAIL(BRDFZ_IO, -1, -1, "cannot read the file (cannot seek back to its start)");
    }
    clearerr(f);
    if (hint > 0 && (uint64_t)hint <= BZ_MAX_FILE_SIZE) {
        cap = (size_t)hint + 1; /* one byte more than expected: the first read then meets the end */
    } else if (hint > 0) {      /* over the limit, or a directory: the first byte tells which */
        errno = 0;
        if (fgetc(f) != EOF)
            return FAIL(BRDFZ_LIMIT, -1, -1, "file is %ld bytes, the limit is %llu", hint,
                        (unsigned long long)BZ_MAX_FILE_SIZE);
        if (ferror(f))
            return read_error(errno, error);
    }
    buf = (uint8_t *)bz_malloc(a, cap);
    if (!buf)
        return FAIL(BRDFZ_OUT_OF_MEMORY, -1, -1, "out of memory for a %zu-byte file", cap - 1);
    for (;;) {
        size_t want = cap - len, got;
        uint8_t *bigger;
        int err;
        errno = 0;
        got = fread(buf + len, 1, want, f);
        err = errno;
        len += got;
        if (got < want) {
            if (ferror(f)) {
                bz_free(a, buf);
                return read_error(err, error);
            }
            *out = buf;
            *size = len;
            return BRDFZ_OK;
        }
        if (len > BZ_MAX_FILE_SIZE) {
            bz_free(a, buf);
            return FAIL(BRDFZ_LIMIT, -1, -1, "file is over %llu bytes, the limit", (unsigned long long)BZ_MAX_FILE_SIZE);
        }
        want = cap > BZ_MAX_FILE_SIZE / 2 ? (size_t)BZ_MAX_FILE_SIZE + 1 : 2 * cap;
        bigger = (uint8_t *)bz_malloc(a, want);
        if (!bigger) {
            bz_free(a, buf);
            return FAIL(BRDFZ_OUT_OF_MEMORY, -1, -1, "out of memory for a %zu-byte file", want - 1);
        }
        memcpy(bigger, buf, len);
        bz_free(a, buf);
        buf = bigger;
        cap = want;
    }
}

brdfz_result brdfz_open_file(const char *path, const brdfz_options *options, brdfz_archive **out, brdfz_error *error)
{
    FILE *f;
    uint8_t *buf = NULL;
    size_t size = 0;
    bz_alloc a;
    brdfz_result r;
    if (!out || !path)
        return FAIL(BRDFZ_BAD_ARGUMENT, -1, -1, "brdfz_open_file: NULL argument");
    *out = NULL;
    f = fopen(path, "rb");
    if (!f)
        return FAIL(BRDFZ_IO, -1, -1, "cannot open the file");
    bz_alloc_init(&a, options);
    r = read_all(f, &a, &buf, &size, error);
    fclose(f);
    if (r != BRDFZ_OK)
        return r;
    r = brdfz_open_memory(buf, size, options, out, error);
    bz_free(&a, buf);
    return r;
}

void brdfz_format_version(const brdfz_archive *arc, int *major, int *minor)
{
    if (major)
        *major = arc ? arc->major : 0;
    if (minor)
        *minor = arc ? arc->minor : 0;
}

void brdfz_version(const brdfz_archive *arc, int *major, int *minor)
{
    brdfz_format_version(arc, major, minor);
}

size_t brdfz_entry_count(const brdfz_archive *arc)
{
    return arc ? arc->n_entries : 0;
}

static brdfz_result entry_at(const brdfz_archive *arc, size_t index, const bz_entry **e, brdfz_error *error)
{
    if (!arc || index >= arc->n_entries)
        return FAIL(BRDFZ_BAD_ARGUMENT, -1, -1, "entry index %zu out of range (%zu entries)", index,
                    arc ? arc->n_entries : 0);
    *e = &arc->entries[index];
    return BRDFZ_OK;
}

brdfz_result brdfz_get_entry_info(const brdfz_archive *arc, size_t index, brdfz_entry_info *out, brdfz_error *error)
{
    const bz_entry *e = NULL;
    brdfz_result r = entry_at(arc, index, &e, error);
    if (r != BRDFZ_OK)
        return r;
    if (!out)
        return FAIL(BRDFZ_BAD_ARGUMENT, -1, -1, "brdfz_get_entry_info: NULL argument");
    out->name = e->name;
    out->name_length = e->name_len;
    out->kind = e->kind;
    out->kind_code = e->kind_code;
    out->record_bytes = e->record_bytes;
    out->body_bytes = e->body_size;
    out->decoded_bytes = e->has_body_frame ? (size_t)e->body_frame.content_size : 0;
    return bz_ok(error);
}

brdfz_result brdfz_find_entry(const brdfz_archive *arc, const char *name, size_t *index, brdfz_error *error)
{
    size_t i, len;
    if (!arc || !name || !index)
        return FAIL(BRDFZ_BAD_ARGUMENT, -1, -1, "brdfz_find_entry: NULL argument");
    len = strlen(name);
    for (i = 0; i < arc->n_entries; i++) {
        if (arc->entries[i].name_len == len && memcmp(arc->entries[i].name, name, len) == 0) {
            *index = i;
            return bz_ok(error);
        }
    }
    return FAIL(BRDFZ_NOT_FOUND, -1, -1, "no entry named '%.200s'", name);
}

brdfz_result brdfz_get_metadata(const brdfz_archive *arc, size_t index, const char **json, size_t *length,
                                brdfz_error *error)
{
    const bz_entry *e = NULL;
    brdfz_result r = entry_at(arc, index, &e, error);
    if (r != BRDFZ_OK)
        return r;
    if (!json)
        return FAIL(BRDFZ_BAD_ARGUMENT, -1, -1, "brdfz_get_metadata: NULL argument");
    *json = e->metadata ? e->metadata : "{}";
    if (length)
        *length = e->metadata ? e->metadata_len : 2;
    return bz_ok(error);
}

static brdfz_result wrong_kind(const bz_entry *e, size_t index, const char *want, brdfz_error *error)
{
    return FAIL(BRDFZ_BAD_ARGUMENT, (int32_t)index, -1, "entry #%zu '%s' is not a %s entry", index, e->name, want);
}

brdfz_result brdfz_get_latent(const brdfz_archive *arc, size_t index, brdfz_latent *out, brdfz_error *error)
{
    const bz_entry *e = NULL;
    brdfz_result r = entry_at(arc, index, &e, error);
    if (r != BRDFZ_OK)
        return r;
    if (e->kind != BRDFZ_KIND_LATENT)
        return wrong_kind(e, index, "latent", error);
    if (!out)
        return FAIL(BRDFZ_BAD_ARGUMENT, -1, -1, "brdfz_get_latent: NULL argument");
    *out = e->latent;
    return bz_ok(error);
}

brdfz_result brdfz_get_residual(const brdfz_archive *arc, size_t index, const brdfz_mainnet **out, brdfz_error *error)
{
    const bz_entry *e = NULL;
    brdfz_result r = entry_at(arc, index, &e, error);
    if (r != BRDFZ_OK)
        return r;
    if (e->kind != BRDFZ_KIND_LATENT)
        return wrong_kind(e, index, "latent", error);
    if (!out)
        return FAIL(BRDFZ_BAD_ARGUMENT, -1, -1, "brdfz_get_residual: NULL argument");
    if (!(e->latent.correction_kind & BRDFZ_CORRECTION_RESIDUAL)) {
        *out = NULL;
        return FAIL(BRDFZ_NOT_FOUND, (int32_t)index, -1, "entry #%zu '%s' has no residual network", index, e->name);
    }
    *out = &e->net;
    return bz_ok(error);
}

brdfz_result brdfz_get_model(const brdfz_archive *arc, size_t index, const uint8_t **bytes, size_t *size,
                             uint8_t sha256[32], brdfz_error *error)
{
    const bz_entry *e = NULL;
    brdfz_result r = entry_at(arc, index, &e, error);
    if (r != BRDFZ_OK)
        return r;
    if (e->kind != BRDFZ_KIND_MODEL)
        return wrong_kind(e, index, "model", error);
    if (bytes)
        *bytes = e->model;
    if (size)
        *size = e->model_size;
    if (sha256)
        memcpy(sha256, e->sha256, 32);
    return bz_ok(error);
}

brdfz_result brdfz_get_mainnet(const brdfz_archive *arc, size_t index, const brdfz_mainnet **out, brdfz_error *error)
{
    const bz_entry *e = NULL;
    brdfz_result r = entry_at(arc, index, &e, error);
    if (r != BRDFZ_OK)
        return r;
    if (e->kind != BRDFZ_KIND_MAINNET)
        return wrong_kind(e, index, "mainnet", error);
    if (!out)
        return FAIL(BRDFZ_BAD_ARGUMENT, -1, -1, "brdfz_get_mainnet: NULL argument");
    *out = &e->net;
    return bz_ok(error);
}

int brdfz_mainnet_is_residual(const brdfz_mainnet *net)
{
    return net ? net->residual : 0;
}

brdfz_dtype brdfz_mainnet_dtype(const brdfz_mainnet *net)
{
    return net->dtype;
}

uint32_t brdfz_mainnet_layers(const brdfz_mainnet *net, const uint16_t **widths)
{
    if (widths)
        *widths = net->widths;
    return net->layers;
}

brdfz_result brdfz_mainnet_layer(const brdfz_mainnet *net, uint32_t layer, const float **W, const float **b,
                                 brdfz_error *error)
{
    if (!net || layer >= net->layers)
        return FAIL(BRDFZ_BAD_ARGUMENT, -1, -1, "mainnet layer %u out of range", layer);
    if (W)
        *W = net->W[layer];
    if (b)
        *b = net->b[layer];
    return bz_ok(error);
}
