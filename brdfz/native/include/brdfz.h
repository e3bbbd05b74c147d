/* brdfz.h: read .brdfz archives (spec/FORMAT.md, versions 2.x and 1.x) and evaluate their BRDFs.
 *
 * C99. Depends on libzstd (>= 1.4) and libm. No global state, no printing: every call returns a
 * brdfz_result and, when given a brdfz_error, fills it with a one-line message naming the problem.
 * An opened archive is immutable, so any number of threads may read and evaluate it at once.
 *
 *     brdfz_archive *arc;
 *     brdfz_error err;
 *     if (brdfz_open_file("gold.brdfz", NULL, &arc, &err) != BRDFZ_OK) { puts(err.message); ... }
 *     const brdfz_mainnet *net;
 *     if (brdfz_get_mainnet(arc, 0, &net, &err) == BRDFZ_OK)
 *         brdfz_mainnet_eval(net, wi, wo, n, rgb, &err);     // f_r in 1/sr, linear RGB
 *     brdfz_close(arc);
 *
 * Opening validates the whole file as spec section 13 requires (CRC-32, zstd frames, metadata
 * JSON and schema, weights, SHA-256 of embedded models): a file with any defect is rejected as a
 * whole, with the category of spec section 13.2.
 */
#ifndef BRDFZ_H
#define BRDFZ_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ------------------------------------------------------------------------------ library version */

/* The version of this library (not of the file format: see brdfz_format_version). The number is
 * MAJOR * 10000 + MINOR * 100 + PATCH, so that `#if BRDFZ_VERSION_NUMBER >= 200` can test it. */
#define BRDFZ_VERSION_MAJOR 0
#define BRDFZ_VERSION_MINOR 2
#define BRDFZ_VERSION_PATCH 0
#define BRDFZ_VERSION_NUMBER (BRDFZ_VERSION_MAJOR * 10000 + BRDFZ_VERSION_MINOR * 100 + BRDFZ_VERSION_PATCH)
#define BRDFZ_STRINGIFY_(x) #x
#define BRDFZ_STRINGIFY(x) BRDFZ_STRINGIFY_(x)
#define BRDFZ_VERSION_STRING \
    BRDFZ_STRINGIFY(BRDFZ_VERSION_MAJOR) "." BRDFZ_STRINGIFY(BRDFZ_VERSION_MINOR) "." \
    BRDFZ_STRINGIFY(BRDFZ_VERSION_PATCH)

/* Marks the public functions: with -fvisibility=hidden (the Makefile's build) a shared libbrdfz
 * exports these and nothing else. Define BRDFZ_API yourself to override (e.g. __declspec). */
#ifndef BRDFZ_API
#if defined(__GNUC__) || defined(__clang__)
#define BRDFZ_API __attribute__((visibility("default")))
#else
#define BRDFZ_API
#endif
#endif

/* The version of the library running (which may differ from the header compiled against, with a
 * shared libbrdfz): the BRDFZ_VERSION_NUMBER and BRDFZ_VERSION_STRING ("MAJOR.MINOR.PATCH", static
 * storage) of its build. */
BRDFZ_API unsigned brdfz_version_number(void);
BRDFZ_API const char *brdfz_version_string(void);

/* ------------------------------------------------------------------------------ results */

typedef enum brdfz_result {
    BRDFZ_OK = 0,
    /* the categories of spec section 13.2: the file is not a valid archive */
    BRDFZ_BAD_MAGIC = 1,
    BRDFZ_TRUNCATED = 2,
    BRDFZ_UNSUPPORTED_VERSION = 3,
    BRDFZ_CHECKSUM = 4,
    BRDFZ_RESERVED_BIT = 5,
    BRDFZ_LIMIT = 6,
    BRDFZ_UNKNOWN_KIND = 7,
    BRDFZ_INVALID_FIELD = 8,
    BRDFZ_TRAILING_DATA = 9,
    BRDFZ_COMPRESSION = 10,
    BRDFZ_METADATA = 11,
    BRDFZ_MODEL_HASH = 12,
    /* not about the file's contents */
    BRDFZ_IO = 13,            /* the file cannot be opened or read */
    BRDFZ_OUT_OF_MEMORY = 14, /* the allocator returned NULL */
    BRDFZ_BAD_ARGUMENT = 15,  /* a NULL pointer, an index out of range, an entry of another kind */
    BRDFZ_NOT_FOUND = 16      /* brdfz_find_entry: no entry of that name; brdfz_get_residual: none */
} brdfz_result;

/* The category's name as spec section 13.2 spells it ("truncated", "checksum", ...; "ok", "io",
 * "out_of_memory", "bad_argument", "not_found"). Never NULL. */
BRDFZ_API const char *brdfz_result_name(brdfz_result result);

typedef struct brdfz_error {
    brdfz_result code;
    int32_t entry;     /* index of the entry concerned, -1 if none */
    int64_t offset;    /* byte offset in the file, -1 if not known */
    char message[320]; /* one line, NUL-terminated, e.g. "entry #1 (byte 233): entry checksum mismatch" */
} brdfz_error;

/* ------------------------------------------------------------------------------ options */

/* Zero-initialised (or NULL) means defaults: malloc/free. Every allocation of the library goes
 * through alloc/free; libzstd's decompression context is the one exception (zstd's stable API
 * allocates it with malloc). */
typedef struct brdfz_options {
    void *(*alloc)(void *user_data, size_t size);
    void (*free)(void *user_data, void *ptr);
    void *user_data;
} brdfz_options;

/* ------------------------------------------------------------------------------ archives */

typedef struct brdfz_archive brdfz_archive;

/* Parse and fully validate `size` bytes. The bytes are copied where needed: `data` may be freed
 * after the call. On failure *out is NULL and nothing is left allocated. */
BRDFZ_API brdfz_result brdfz_open_memory(const void *data, size_t size, const brdfz_options *options,
                                         brdfz_archive **out, brdfz_error *error);

/* Read the whole file (at most 1 GiB, spec section 12; a pipe too), then brdfz_open_memory.
 * BRDFZ_IO when it cannot be opened or read (a directory: "is a directory, not a file"). */
BRDFZ_API brdfz_result brdfz_open_file(const char *path, const brdfz_options *options, brdfz_archive **out,
                                       brdfz_error *error);

/* Release everything of the archive (its entries, mainnets and strings). NULL is allowed. */
BRDFZ_API void brdfz_close(brdfz_archive *archive);

/* The format version of the file (its header's major and minor: 2 and 0 for a 2.0 archive); 0 and
 * 0 for a NULL archive. Either pointer may be NULL. */
BRDFZ_API void brdfz_format_version(const brdfz_archive *archive, int *major, int *minor);
/* The same as brdfz_format_version, under its older name (the file's version, not the library's). */
BRDFZ_API void brdfz_version(const brdfz_archive *archive, int *major, int *minor);

/* Entries in file order, entries of unknown optional kinds included (kind BRDFZ_KIND_UNKNOWN). */
BRDFZ_API size_t brdfz_entry_count(const brdfz_archive *archive);

typedef enum brdfz_kind {
    BRDFZ_KIND_UNKNOWN = 0, /* an entry of a kind this library does not know, flagged Optional */
    BRDFZ_KIND_LATENT = 1,
    BRDFZ_KIND_MAINNET = 2,
    BRDFZ_KIND_MODEL = 3
} brdfz_kind;

typedef struct brdfz_entry_info {
    const char *name;      /* NUL-terminated UTF-8, owned by the archive */
    size_t name_length;    /* bytes, without the NUL */
    brdfz_kind kind;
    int kind_code;         /* the Kind byte of the record (4-255 for BRDFZ_KIND_UNKNOWN) */
    size_t record_bytes;   /* bytes of the entry record in the file, its check included */
    size_t body_bytes;     /* bytes of the record's Body field (as stored, compressed) */
    size_t decoded_bytes;  /* bytes of its decompressed payload (weights of a mainnet or residual, model), else 0 */
} brdfz_entry_info;

BRDFZ_API brdfz_result brdfz_get_entry_info(const brdfz_archive *archive, size_t index, brdfz_entry_info *out,
                                            brdfz_error *error);

/* Index of the entry named `name` (compared as bytes); BRDFZ_NOT_FOUND if there is none. */
BRDFZ_API brdfz_result brdfz_find_entry(const brdfz_archive *archive, const char *name, size_t *index,
                                        brdfz_error *error);

/* The entry's metadata object as JSON text (UTF-8, NUL-terminated, owned by the archive): the
 * object's text as stored (1.x entry metadata, or its element of the 2.0 metadata block), the
 * object a compact metadata field stands for (spec section 9.3), or "{}" when there is none.
 * *length (may be NULL) receives its length in bytes. */
BRDFZ_API brdfz_result brdfz_get_metadata(const brdfz_archive *archive, size_t index, const char **json,
                                          size_t *length, brdfz_error *error);

/* ------------------------------------------------------------------------------ latent entries */

#define BRDFZ_MAX_LATENT_DIM 64

/* The bits of a latent's Correction_Kind (spec section 7.1), applied in the spec's order. */
#define BRDFZ_CORRECTION_GAIN_OFFSET 1 /* the 6 values: y_c += v[3 + c], then f_r,c *= exp(v[c]) */
#define BRDFZ_CORRECTION_MEAN_COS 2    /* f_r /= max((cos theta_i + cos theta_o) / 2, 0.001) */
#define BRDFZ_CORRECTION_RESIDUAL 4    /* y_c += r_c(x): a residual network, brdfz_get_residual */

typedef struct brdfz_latent {
    uint32_t dim;                      /* 1 to 64 */
    float z[BRDFZ_MAX_LATENT_DIM];     /* the latent, converted exactly to float32 */
    int z_dtype;                       /* how it is stored: 1 float32, 2 float16 */
    uint8_t model_id[16];              /* first 16 bytes of the decoder model's SHA-256 */
    int has_model_sha256;              /* 1.x entries name the full SHA-256 */
    uint8_t model_sha256[32];
    const char *model_name;            /* "" when not recorded; owned by the archive */
    int correction_kind;               /* the stored Correction_Kind: 0 none, else 1-7, bits BRDFZ_CORRECTION_* */
    uint32_t correction_count;         /* 6 with BRDFZ_CORRECTION_GAIN_OFFSET (kinds 1, 3, 5, 7), else 0 */
    float correction[6];
    int64_t model_entry;               /* index of the embedded model entry that decodes it, or -1 */
} brdfz_latent;

BRDFZ_API brdfz_result brdfz_get_latent(const brdfz_archive *archive, size_t index, brdfz_latent *out,
                                        brdfz_error *error);

/* ------------------------------------------------------------------------------ model entries */

/* The embedded model file (ONNX bytes, SHA-256 checked at open), owned by the archive. */
BRDFZ_API brdfz_result brdfz_get_model(const brdfz_archive *archive, size_t index, const uint8_t **bytes,
                                       size_t *size, uint8_t sha256[32], brdfz_error *error);

/* ------------------------------------------------------------------------------ mainnet entries */

typedef enum brdfz_dtype {
    BRDFZ_DTYPE_FLOAT32 = 1,
    BRDFZ_DTYPE_FLOAT16 = 2,
    BRDFZ_DTYPE_INT8 = 3,
    BRDFZ_DTYPE_MIXED = 4,
    BRDFZ_DTYPE_MIXED8 = 5
} brdfz_dtype;

typedef struct brdfz_mainnet brdfz_mainnet; /* owned by its archive; dequantized to float32 */

/* A mainnet entry's network and a latent's residual network share this type; each is evaluated only
 * by its own functions (brdfz_mainnet_eval* and brdfz_mainnet_merl_table for a mainnet entry,
 * brdfz_residual_eval* for a residual; BRDFZ_BAD_ARGUMENT otherwise). 1 for a residual, else 0. */
BRDFZ_API int brdfz_mainnet_is_residual(const brdfz_mainnet *net);

BRDFZ_API brdfz_result brdfz_get_mainnet(const brdfz_archive *archive, size_t index,
                                         const brdfz_mainnet **out, brdfz_error *error);

BRDFZ_API brdfz_dtype brdfz_mainnet_dtype(const brdfz_mainnet *net);
/* Number of dense layers L; widths[0..L] (n0 = 4, nL = 3) through *widths (owned by the net). */
BRDFZ_API uint32_t brdfz_mainnet_layers(const brdfz_mainnet *net, const uint16_t **widths);
/* Layer l (0-based): W row-major of shape (widths[l], widths[l + 1]) and b of widths[l + 1] values,
 * the float32 values the stored weights stand for (spec section 7.2). */
BRDFZ_API brdfz_result brdfz_mainnet_layer(const brdfz_mainnet *net, uint32_t layer, const float **W,
                                           const float **b, brdfz_error *error);

/* f_r (1/sr, linear RGB) for n direction pairs in the local shading frame (z = the normal):
 * wi[3k..3k+2] and wo[3k..3k+2] unit vectors, rgb[3k..3k+2] the result; 0 where wi.z <= 0 or
 * wo.z <= 0. Float32 throughout; the features come from the directions by the trig-free form of
 * spec section 10. Thread-safe. */
BRDFZ_API brdfz_result brdfz_mainnet_eval(const brdfz_mainnet *net, const float *wi, const float *wo,
                                          size_t n, float *rgb, brdfz_error *error);

/* The same at Rusinkiewicz angles angles[3k..3k+2] = (theta_h, theta_d, phi_d) in radians: the
 * features are computed from the angles in double and rounded once to float32, and the horizon
 * rule uses cos theta_i, cos theta_o of the angles (spec section 10). */
BRDFZ_API brdfz_result brdfz_mainnet_eval_angles(const brdfz_mainnet *net, const double *angles, size_t n,
                                                 float *rgb, brdfz_error *error);

#define BRDFZ_MERL_TH 90
#define BRDFZ_MERL_TD 90
#define BRDFZ_MERL_PD 180
#define BRDFZ_MERL_BINS (90 * 90 * 180)

/* The bin-centre angles of MERL bin (i, j, k) (spec section 11), bin = (i * 90 + j) * 180 + k. */
BRDFZ_API void brdfz_merl_bin_angles(uint32_t bin, double angles[3]);

/* f_r at the centres of the MERL bins bins[0..n-1] (each below BRDFZ_MERL_BINS); 0 for a bin
 * whose centre is below the horizon. */
BRDFZ_API brdfz_result brdfz_mainnet_eval_bins(const brdfz_mainnet *net, const uint32_t *bins, size_t n,
                                               float *rgb, brdfz_error *error);

/* The whole 90 x 90 x 180 MERL table: rgb[3 * bin + c] = f_r (1/sr) of channel c at the bin's
 * centre, -1 for a bin whose centre is below the horizon (MERL's "missing"). rgb holds
 * 3 * BRDFZ_MERL_BINS floats. */
BRDFZ_API brdfz_result brdfz_mainnet_merl_table(const brdfz_mainnet *net, float *rgb, brdfz_error *error);

/* ------------------------------------------------------------------------------ residual networks */

/* The residual network of a latent entry whose correction_kind has BRDFZ_CORRECTION_RESIDUAL:
 * a brdfz_mainnet owned by the archive, dequantized at open (read it with brdfz_mainnet_dtype,
 * brdfz_mainnet_layers, brdfz_mainnet_layer; evaluate it with brdfz_residual_eval*).
 * BRDFZ_NOT_FOUND (*out = NULL) for a latent without one; BRDFZ_BAD_ARGUMENT for another kind. */
BRDFZ_API brdfz_result brdfz_get_residual(const brdfz_archive *archive, size_t index,
                                          const brdfz_mainnet **out, brdfz_error *error);

/* A latent's residual network r (spec section 7.1): the network of section 10 without the ReLU
 * after its last layer, r[3k..3k+2] = r_c(x) for the features x of direction pair k (the same
 * features as brdfz_mainnet_eval: trig-free from wi, wo) or of the angles (as
 * brdfz_mainnet_eval_angles). Mapped units, may be negative: a renderer adds r to its decoder's
 * mapped output y before the inverse value mapping. Computed below the horizon too (f_r is 0
 * there whatever r is). Float32 throughout. Thread-safe. */
BRDFZ_API brdfz_result brdfz_residual_eval(const brdfz_mainnet *residual, const float *wi, const float *wo,
                                           size_t n, float *r, brdfz_error *error);
BRDFZ_API brdfz_result brdfz_residual_eval_angles(const brdfz_mainnet *residual, const double *angles,
                                                  size_t n, float *r, brdfz_error *error);

#ifdef __cplusplus
}
#endif

#endif /* BRDFZ_H */
