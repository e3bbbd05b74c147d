/* brdfzc: the command-line face of libbrdfz.
 *
 *   brdfzc info FILE           the archive's entries, one per line
 *   brdfzc info --json FILE    everything the library reads, as JSON (entries, latents, weights, metadata)
 *   brdfzc eval FILE ENTRY     reads "wi.x wi.y wi.z wo.x wo.y wo.z" lines on stdin, prints "r g b" (f_r, 1/sr)
 *
 * Errors: one line on stderr naming the file and the problem, exit status 1. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "brdfz.h"

static const char *kind_name(brdfz_kind k)
{
    switch (k) {
    case BRDFZ_KIND_LATENT: return "latent";
    case BRDFZ_KIND_MAINNET: return "mainnet";
    case BRDFZ_KIND_MODEL: return "model";
    case BRDFZ_KIND_UNKNOWN: break;
    }
    return "unknown";
}

static const char *dtype_name(brdfz_dtype d)
{
    static const char *names[] = {"?", "float32", "float16", "int8", "mixed", "mixed8"};
    return (int)d >= 1 && (int)d <= 5 ? names[d] : "?";
}

static int fail(const char *path, const brdfz_error *err)
{
    fprintf(stderr, "brdfzc: %s: %s: %s\n", path, brdfz_result_name(err->code), err->message);
    return 1;
}

static void json_string(const char *s)
{
    putchar('"');
    for (; *s; s++) {
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\')
            printf("\\%c", c);
        else if (c < 0x20)
            printf("\\u%04x", c);
        else
            putchar(c);
    }
    putchar('"');
}

static void hex(const uint8_t *p, size_t n)
{
    size_t i;
    putchar('"');
    for (i = 0; i < n; i++)
        printf("%02x", p[i]);
    putchar('"');
}

static void floats(const float *v, size_t n)
{
    size_t i;
    putchar('[');
    for (i = 0; i < n; i++)
        printf("%s%.9g", i ? "," : "", (double)v[i]);
    putchar(']');
}

/* "dtype", "widths" and "layers" of a mainnet or a latent's residual network */
static void net_json(const brdfz_mainnet *net)
{
    const uint16_t *w;
    uint32_t L = brdfz_mainnet_layers(net, &w), l;
    printf("\"dtype\":\"%s\",\"widths\":[", dtype_name(brdfz_mainnet_dtype(net)));
    for (l = 0; l <= L; l++)
        printf("%s%u", l ? "," : "", w[l]);
    printf("],\"layers\":[");
    for (l = 0; l < L; l++) {
        const float *W, *b;
        uint32_t r;
        brdfz_mainnet_layer(net, l, &W, &b, NULL);
        printf("%s{\"W\":[", l ? "," : "");
        for (r = 0; r < w[l]; r++) {
            printf("%s", r ? "," : "");
            floats(W + (size_t)r * w[l + 1], w[l + 1]);
        }
        printf("],\"b\":");
        floats(b, w[l + 1]);
        putchar('}');
    }
    putchar(']');
}

static void net_text(const brdfz_mainnet *net)
{
    const uint16_t *w;
    uint32_t L = brdfz_mainnet_layers(net, &w), l;
    printf("%s ", dtype_name(brdfz_mainnet_dtype(net)));
    for (l = 0; l <= L; l++)
        printf("%s%u", l ? "-" : "", w[l]);
}

static int info_json(const brdfz_archive *arc, const char *path)
{
    size_t i, n = brdfz_entry_count(arc);
    int major, minor;
    brdfz_error err;
    brdfz_version(arc, &major, &minor);
    printf("{\"format_version\":\"%d.%d\",\"entries\":[", major, minor);
    for (i = 0; i < n; i++) {
        brdfz_entry_info info;
        const char *meta;
        if (brdfz_get_entry_info(arc, i, &info, &err) != BRDFZ_OK ||
            brdfz_get_metadata(arc, i, &meta, NULL, &err) != BRDFZ_OK)
            return fail(path, &err);
        printf("%s{\"name\":", i ? "," : "");
        json_string(info.name);
        printf(",\"kind\":\"%s\",\"kind_code\":%d,\"record_bytes\":%zu,\"metadata\":%s", kind_name(info.kind),
               info.kind_code, info.record_bytes, meta);
        if (info.kind == BRDFZ_KIND_LATENT) {
            brdfz_latent z;
            if (brdfz_get_latent(arc, i, &z, &err) != BRDFZ_OK)
                return fail(path, &err);
            printf(",\"dim\":%u,\"dtype\":\"%s\",\"z\":", z.dim, z.z_dtype == 1 ? "float32" : "float16");
            floats(z.z, z.dim);
            printf(",\"model_id\":");
            hex(z.model_id, 16);
            if (z.has_model_sha256) {
                printf(",\"model_sha256\":");
                hex(z.model_sha256, 32);
            }
            printf(",\"model_name\":");
            json_string(z.model_name);
            printf(",\"model_entry\":%lld,\"correction_kind\":%d", (long long)z.model_entry, z.correction_kind);
            /* as brdfz's reader: the correction (kind 1-3) apart from the residual network (bit 2) */
            if (z.correction_kind & (BRDFZ_CORRECTION_GAIN_OFFSET | BRDFZ_CORRECTION_MEAN_COS)) {
                printf(",\"correction\":{\"kind\":%d,\"values\":", z.correction_kind & ~BRDFZ_CORRECTION_RESIDUAL);
                floats(z.correction, z.correction_count);
                putchar('}');
            }
            if (z.correction_kind & BRDFZ_CORRECTION_RESIDUAL) {
                const brdfz_mainnet *res;
                if (brdfz_get_residual(arc, i, &res, &err) != BRDFZ_OK)
                    return fail(path, &err);
                printf(",\"residual\":{");
                net_json(res);
                putchar('}');
            }
        } else if (info.kind == BRDFZ_KIND_MAINNET) {
            const brdfz_mainnet *net;
            if (brdfz_get_mainnet(arc, i, &net, &err) != BRDFZ_OK)
                return fail(path, &err);
            putchar(',');
            net_json(net);
        } else if (info.kind == BRDFZ_KIND_MODEL) {
            const uint8_t *bytes;
            size_t size;
            uint8_t sha[32];
            if (brdfz_get_model(arc, i, &bytes, &size, sha, &err) != BRDFZ_OK)
                return fail(path, &err);
            printf(",\"sha256\":");
            hex(sha, 32);
            printf(",\"model_bytes\":%zu,\"content_hex\":", size);
            hex(bytes, size);
        }
        putchar('}');
    }
    printf("]}\n");
    return 0;
}

static int info(const brdfz_archive *arc, const char *path)
{
    size_t i, n = brdfz_entry_count(arc);
    int major, minor;
    brdfz_error err;
    brdfz_version(arc, &major, &minor);
    printf("%s: format %d.%d, %zu entries\n", path, major, minor, n);
    for (i = 0; i < n; i++) {
        brdfz_entry_info e;
        if (brdfz_get_entry_info(arc, i, &e, &err) != BRDFZ_OK)
            return fail(path, &err);
        printf("%zu\t%s\t%zu bytes\t%s", i, kind_name(e.kind), e.record_bytes, e.name);
        if (e.kind == BRDFZ_KIND_MAINNET) {
            const brdfz_mainnet *net;
            brdfz_get_mainnet(arc, i, &net, NULL);
            putchar('\t');
            net_text(net);
        } else if (e.kind == BRDFZ_KIND_LATENT) {
            brdfz_latent z;
            const brdfz_mainnet *res;
            brdfz_get_latent(arc, i, &z, NULL);
            printf("\td=%u %s", z.dim, z.model_name[0] ? z.model_name : "(unnamed model)");
            if (z.correction_kind)
                printf(" correction=%d", z.correction_kind);
            if (brdfz_get_residual(arc, i, &res, NULL) == BRDFZ_OK) {
                printf(" residual=");
                net_text(res);
            }
        }
        putchar('\n');
    }
    return 0;
}

static int eval(const brdfz_archive *arc, const char *path, const char *name)
{
    enum { CHUNK = 4096 };
    static float wi[3 * CHUNK], wo[3 * CHUNK], rgb[3 * CHUNK];
    const brdfz_mainnet *net;
    brdfz_error err;
    size_t index, n = 0, i, line = 0;
    char buf[1024];
    int done = 0;
    if (brdfz_find_entry(arc, name, &index, &err) != BRDFZ_OK || brdfz_get_mainnet(arc, index, &net, &err) != BRDFZ_OK)
        return fail(path, &err);
    while (!done) {
        if (fgets(buf, sizeof buf, stdin)) {
            char *p = buf, *q;
            float v[6];
            int k;
            line++;
            for (k = 0; k < 6; k++) {
                errno = 0;
                v[k] = strtof(p, &q);
                if (q == p || errno == ERANGE)
                    break;
                p = q;
            }
            while (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n')
                p++;
            if (k == 0 && *p == '\0')
                continue; /* a blank line */
            if (k < 6 || *p) {
                fprintf(stderr, "brdfzc: %s: stdin line %zu: expected six numbers (wi and wo)\n", path, line);
                return 1;
            }
            memcpy(wi + 3 * n, v, 3 * sizeof(float));
            memcpy(wo + 3 * n, v + 3, 3 * sizeof(float));
            n++;
        } else {
            done = 1;
        }
        if (n == CHUNK || (done && n)) {
            if (brdfz_mainnet_eval(net, wi, wo, n, rgb, &err) != BRDFZ_OK)
                return fail(path, &err);
            for (i = 0; i < n; i++)
                printf("%.9g %.9g %.9g\n", (double)rgb[3 * i], (double)rgb[3 * i + 1], (double)rgb[3 * i + 2]);
            n = 0;
        }
    }
    return fflush(stdout) == 0 ? 0 : 1;
}

int main(int argc, char **argv)
{
    brdfz_archive *arc;
    brdfz_error err;
    const char *path;
    int rc, as_json = argc >= 3 && strcmp(argv[2], "--json") == 0;
    if (argc >= 3 && strcmp(argv[1], "info") == 0 && argc == 3 + as_json) {
        path = argv[2 + as_json];
    } else if (argc == 4 && strcmp(argv[1], "eval") == 0) {
        path = argv[2];
    } else {
        fprintf(stderr, "usage: brdfzc info [--json] FILE | brdfzc eval FILE ENTRY\n");
        return 2;
    }
    if (brdfz_open_file(path, NULL, &arc, &err) != BRDFZ_OK)
        return fail(path, &err);
    if (argv[1][0] == 'i')
        rc = as_json ? info_json(arc, path) : info(arc, path);
    else
        rc = eval(arc, path, argv[3]);
    brdfz_close(arc);
    return rc;
}
