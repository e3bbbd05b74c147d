/* The in-memory archive and the entry passes (archive_body.c) shared by the 2.x and 1.x readers.
 * Included by archive.c, the readers (decode_v1.c, decode_v2.c) and archive_body.c; it declares
 * nothing archive.c defines, so the readers never depend on the public entry points above them. */
#ifndef BRDFZ_ARCHIVE_INTERNAL_H
#define BRDFZ_ARCHIVE_INTERNAL_H

#include "byteset.h"
#include "internal.h"

enum metadata_form {
    META_NONE,     /* {} */
    META_JSON,     /* 1.x: the Metadata field is JSON text */
    META_ZSTD,     /* 1.x: the Metadata field is a zstd frame of JSON text */
    META_COMPACT,  /* 2.0: compact items in the record */
    META_BLOCK     /* 2.0: the json_slot-th object of the metadata block */
};

typedef struct bz_entry {
    char *name;
    size_t name_len;
    int kind_code;
    brdfz_kind kind;
    uint8_t flags;
    size_t offset, record_bytes;
    char where[320]; /* "entry #i 'name' (byte n)" for messages */
    /* pass 1: views into the caller's bytes, valid only while opening */
    const uint8_t *body, *meta;
    size_t body_size, meta_size;
    enum metadata_form meta_form;
    size_t json_slot;
    bz_frame meta_frame, body_frame;
    int has_body_frame;
    uint64_t payload_size; /* mainnet, a latent's residual: the S of spec section 7.2 */
    /* contents */
    char *metadata;
    size_t metadata_len;
    brdfz_latent latent;
    char *latent_model_name; /* 1.x: the name in the body (owned) */
    brdfz_mainnet net;       /* a mainnet entry's network, or a latent entry's residual network */
    uint8_t *model;
    size_t model_size;
    uint8_t sha256[32];
} bz_entry;

typedef struct bz_model_record {
    uint8_t id[16];
    char *name;
} bz_model_record;

struct brdfz_archive {
    bz_alloc alloc;
    int major, minor;
    size_t n_entries;
    bz_entry *entries;
    size_t n_models;
    bz_model_record *models;
    uint64_t decoded_total;
    void *dctx;
    bz_byteset names;   /* while opening: the entry names seen so far */
    bz_byteset digests; /* while opening: the SHA-256 of the model entries seen so far */
};

/* Pass 1 of an entry's kind (spec 13.3 step 8.9 / appendix A step 6.9). `models` is the 2.0 model
 * count (latent bodies of 1.x are checked by the 1.x reader). */
brdfz_result bz_plan_body(brdfz_archive *arc, bz_entry *e, int32_t index, brdfz_error *error);
/* Pass 1 of a mainNet's fields at `fields` (filling `size` bytes: the payload frame ends them), a
 * kind-2 body or a latent's residual (residual = 1): into e->net, e->body_frame. */
brdfz_result bz_plan_net(brdfz_archive *arc, bz_entry *e, int32_t index, const uint8_t *fields, size_t size,
                         int residual, brdfz_error *error);
/* The end of the entry records: no trailing bytes, and the frames' declared sizes within the limit. */
brdfz_result bz_plan_end(const brdfz_archive *arc, size_t pos, size_t n, brdfz_error *error);
/* Validates a name (rules of 5.2, unique among entries[0..index)), copies it into e. */
brdfz_result bz_take_name(brdfz_archive *arc, bz_entry *e, int32_t index, const uint8_t *name, size_t len,
                          const char *where, brdfz_error *error);
/* Pass 2 of an entry's body: decompress its frame into *out (NULL if it has none), then check and
 * keep its contents (weights, model hash; takes *out). The metadata is the caller's. */
brdfz_result bz_inflate_body(brdfz_archive *arc, bz_entry *e, int32_t index, uint8_t **out, brdfz_error *error);
brdfz_result bz_use_body(brdfz_archive *arc, bz_entry *e, int32_t index, uint8_t *out, brdfz_error *error);
/* Keys of the archive's byte sets (ctx is the archive): entry names, model entries' SHA-256. */
const uint8_t *bz_name_key(void *ctx, int32_t index, size_t *len);
const uint8_t *bz_digest_key(void *ctx, int32_t index, size_t *len);
/* The metadata text of an entry: copied from text[0..len) */
brdfz_result bz_set_metadata(brdfz_archive *arc, bz_entry *e, const char *text, size_t len, brdfz_error *error);

#endif
