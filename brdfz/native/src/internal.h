/* Declarations shared by the library's translation units (not installed). */
#ifndef BRDFZ_INTERNAL_H
#define BRDFZ_INTERNAL_H

#include <stddef.h>
#include <stdint.h>

#include "brdfz.h"

/* ---- limits of spec section 12 */
#define BZ_MAX_FILE_SIZE ((uint64_t)1 << 30)
#define BZ_MAX_ENTRIES 65536u
#define BZ_MAX_MODELS 65536u
#define BZ_MAX_BLOCK_BYTES ((uint64_t)1 << 24)      /* 2.0 metadata block, stored and decoded */
#define BZ_MAX_V1_METADATA_BYTES 65536u              /* 1.x entry metadata, stored and decoded */
#define BZ_MAX_COMPACT_BYTES 765u
#define BZ_MAX_BODY_BYTES ((uint64_t)(64u << 20) + (64u << 10))
#define BZ_MAX_NAME_BYTES 255u
#define BZ_MAX_LAYERS 32u
#define BZ_MAX_WIDTH 4096u
#define BZ_MAX_PARAMS 1000000u
#define BZ_MAX_PAYLOAD (4u * BZ_MAX_PARAMS + 8u * BZ_MAX_LAYERS)
#define BZ_MAX_MODEL_BYTES ((uint64_t)1 << 26)
#define BZ_MAX_WINDOW ((uint64_t)1 << 27)
#define BZ_MAX_DECODED_TOTAL ((uint64_t)1 << 30)
#define BZ_MAX_JSON_DEPTH 32

/* ---- allocation through the user's callbacks */
typedef struct bz_alloc {
    void *(*alloc)(void *user_data, size_t size);
    void (*free)(void *user_data, void *ptr);
    void *user_data;
} bz_alloc;

void bz_alloc_init(bz_alloc *a, const brdfz_options *options);
void *bz_malloc(const bz_alloc *a, size_t size); /* size 0 allocates 1 byte */
void *bz_calloc(const bz_alloc *a, size_t count, size_t size); /* NULL on overflow too */
void bz_free(const bz_alloc *a, void *ptr);

/* ---- errors: fill *error (may be NULL) and return code */
brdfz_result bz_fail(brdfz_error *error, brdfz_result code, int32_t entry, int64_t offset,
                     const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 5, 6)))
#endif
    ;
brdfz_result bz_ok(brdfz_error *error);
/* bz_fail on the `error` of the calling function */
#define FAIL(code, entry_index, off, ...) bz_fail(error, code, entry_index, off, __VA_ARGS__)

/* ---- byte helpers */
static inline uint16_t bz_u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static inline uint32_t bz_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
float bz_f32(const uint8_t *p);
float bz_f16(const uint8_t *p); /* exact float16 -> float32, subnormals, inf and NaN included */
int bz_is_finite(float v);

/* ---- checks */
uint32_t bz_crc32(uint32_t crc, const uint8_t *data, size_t size); /* zlib's crc32() semantics */
void bz_sha256(const uint8_t *data, size_t size, uint8_t out[32]);

/* Well-formed UTF-8 (no overlong forms, no surrogates, nothing above U+10FFFF). Returns 1 if valid;
 * else 0 and *bad_at the offset of the first bad sequence. */
int bz_utf8_valid(const uint8_t *s, size_t n, size_t *bad_at);
/* A control character (Unicode category Cc) in valid UTF-8: returns 1 and its code point. */
int bz_utf8_control(const uint8_t *s, size_t n, uint32_t *code);
/* Why a name breaks the rules of spec section 5.2 (NULL if it does not); `buf` holds the text. */
const char *bz_name_problem(const uint8_t *s, size_t n, char *buf, size_t bufsize);
/* Why a model name breaks its rules (UTF-8, no control characters; empty names are the caller's
 * business); NULL if it does not. */
const char *bz_model_name_problem(const uint8_t *s, size_t n, char *buf, size_t bufsize);

/* ---- zstd frames (spec section 8) */
typedef struct bz_frame {
    const uint8_t *src;
    size_t size;           /* bytes of the field holding the frame */
    uint64_t content_size; /* declared Frame_Content_Size */
    const char *what;      /* "metadata block", "mainnet payload", ... for messages */
} bz_frame;

/* Check a frame's header (pass 1; nothing is decompressed). expected < 0: no required size. */
brdfz_result bz_frame_header(const uint8_t *src, size_t size, const char *what, uint64_t limit,
                             int64_t expected, bz_frame *out, brdfz_error *error, int32_t entry,
                             const char *where);
/* Decompress into dst (content_size bytes), enforcing the frame rules of section 8. */
brdfz_result bz_frame_decompress(void *dctx, const bz_frame *frame, uint8_t *dst, brdfz_error *error,
                                 int32_t entry, const char *where);

/* ---- strict JSON and the metadata schema (spec section 9.1) */
typedef struct bz_span {
    size_t start, end;
} bz_span;

/* Validate one metadata object (as_block = 0) or a 2.0 metadata block (as_block = 1: a JSON array
 * of metadata objects; *spans, allocated with `a`, receives each element's byte range and *count
 * their number). Returns BRDFZ_OK, BRDFZ_METADATA with the reason in why[], or BRDFZ_OUT_OF_MEMORY. */
brdfz_result bz_json_metadata(const bz_alloc *a, const uint8_t *text, size_t size, int as_block,
                              bz_span **spans, size_t *count, char *why, size_t why_size);

/* The object compact metadata stands for (spec section 9.3), as JSON text allocated with `a`;
 * BRDFZ_METADATA with the reason in why[] if the items are malformed. */
brdfz_result bz_compact_metadata(const bz_alloc *a, const uint8_t *items, size_t size, char **json,
                                 size_t *json_size, char *why, size_t why_size);

/* ---- mainnet */
struct brdfz_mainnet {
    brdfz_dtype dtype;
    int residual;            /* a latent's residual network: no ReLU after the last layer, its output is r */
    uint32_t layers;
    uint16_t widths[BZ_MAX_LAYERS + 1];
    uint32_t max_width;
    float *W[BZ_MAX_LAYERS]; /* row-major (in, out), as stored */
    float *b[BZ_MAX_LAYERS];
    float *storage;          /* one allocation holding every W and b */
    const bz_alloc *alloc;   /* the archive's allocator (evaluation scratch for wide nets) */
};

/* Body fields before the payload frame (pass 1): arch, dtype, widths, parameter count, the size
 * S the payload must have. Returns the byte offset of the frame in *head. The same fields make a
 * kind-2 body (residual = 0) and a latent's residual network (residual = 1: the messages name the
 * "residual", and net->residual is set). */
brdfz_result bz_mainnet_plan(const uint8_t *body, size_t size, int major, int residual, brdfz_mainnet *net,
                             size_t *head, uint64_t *payload_size, brdfz_error *error, int32_t entry,
                             const char *where);
/* The name of a net's fields in messages: "mainnet" or "residual". */
static inline const char *bz_net_what(const brdfz_mainnet *net) { return net->residual ? "residual" : "mainnet"; }
/* Dequantize a validated-size payload into net (allocated with `a`); invalid_field on -128,
 * a negative or non-finite scale, a non-finite value. */
brdfz_result bz_mainnet_load(const bz_alloc *a, brdfz_mainnet *net, const uint8_t *payload, size_t size,
                             brdfz_error *error, int32_t entry, const char *where);
void bz_mainnet_release(const bz_alloc *a, brdfz_mainnet *net);

#endif
