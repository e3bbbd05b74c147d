/* Fuzz driver: opens every file named in a list (one path per line) with brdfz_open_memory and,
 * when one opens, reads everything the API offers and evaluates every mainnet and residual network.
 * Built with -fsanitize=address,undefined it turns memory errors and undefined behaviour into crashes; its
 * output, "ok PATH" or "CATEGORY PATH" per file, lets the caller check each verdict. One process
 * for many files: thousands of inputs in seconds. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "brdfz.h"

static unsigned char *read_all(const char *path, size_t *size)
{
    FILE *f = fopen(path, "rb");
    unsigned char *buf;
    long n;
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    n = ftell(f);
    fseek(f, 0, SEEK_SET);
    buf = (unsigned char *)malloc(n > 0 ? (size_t)n : 1);
    if (buf && fread(buf, 1, (size_t)n, f) != (size_t)n) {
        free(buf);
        buf = NULL;
    }
    fclose(f);
    *size = (size_t)n;
    return buf;
}

static void exercise(const brdfz_archive *arc)
{
    size_t i, n = brdfz_entry_count(arc);
    static const float wi[6] = {0.0f, 0.0f, 1.0f, 0.6f, 0.0f, 0.8f}, wo[6] = {0.0f, 0.0f, 1.0f, -0.6f, 0.0f, 0.8f};
    static const double angles[6] = {0.1, 0.2, 0.3, 1.2, 1.0, 0.0};
    static const uint32_t bins[2] = {0, BRDFZ_MERL_BINS - 1};
    float rgb[6];
    for (i = 0; i < n; i++) {
        brdfz_entry_info info;
        const char *meta;
        size_t len, found;
        brdfz_get_entry_info(arc, i, &info, NULL);
        brdfz_get_metadata(arc, i, &meta, &len, NULL);
        if (strlen(meta) != len)
            abort(); /* the text must be one NUL-terminated string */
        if (brdfz_find_entry(arc, info.name, &found, NULL) != BRDFZ_OK || found != i)
            abort();
        if (info.kind == BRDFZ_KIND_LATENT) {
            brdfz_latent z;
            const brdfz_mainnet *res = NULL;
            brdfz_result got;
            brdfz_get_latent(arc, i, &z, NULL);
            if (strlen(z.model_name) > 255 || z.correction_kind < 0 || z.correction_kind > 7)
                abort();
            got = brdfz_get_residual(arc, i, &res, NULL);
            if ((got == BRDFZ_OK) != !!(z.correction_kind & BRDFZ_CORRECTION_RESIDUAL) || (got == BRDFZ_OK) != !!res)
                abort();
            if (res) {
                const uint16_t *w;
                uint32_t l, L = brdfz_mainnet_layers(res, &w);
                if (!brdfz_mainnet_is_residual(res) || w[0] != 4 || w[L] != 3)
                    abort();
                for (l = 0; l < L; l++) {
                    const float *W, *b;
                    brdfz_mainnet_layer(res, l, &W, &b, NULL);
                    if (W[(size_t)w[l] * w[l + 1] - 1] != W[(size_t)w[l] * w[l + 1] - 1] || b[w[l + 1] - 1] != b[w[l + 1] - 1])
                        abort(); /* read the last value of each tensor; dequantized weights are never NaN */
                }
                brdfz_residual_eval(res, wi, wo, 2, rgb, NULL);
                brdfz_residual_eval_angles(res, angles, 2, rgb, NULL);
                if (brdfz_mainnet_eval(res, wi, wo, 2, rgb, NULL) != BRDFZ_BAD_ARGUMENT)
                    abort(); /* a residual is not a mainnet */
            }
        } else if (info.kind == BRDFZ_KIND_MODEL) {
            const uint8_t *bytes;
            size_t size;
            brdfz_get_model(arc, i, &bytes, &size, NULL, NULL);
        } else if (info.kind == BRDFZ_KIND_MAINNET) {
            const brdfz_mainnet *net;
            brdfz_get_mainnet(arc, i, &net, NULL);
            brdfz_mainnet_eval(net, wi, wo, 2, rgb, NULL);
            brdfz_mainnet_eval_angles(net, angles, 2, rgb, NULL);
            brdfz_mainnet_eval_bins(net, bins, 2, rgb, NULL);
            if (brdfz_residual_eval_angles(net, angles, 2, rgb, NULL) != BRDFZ_BAD_ARGUMENT)
                abort(); /* nor a mainnet a residual */
        }
    }
}

int main(int argc, char **argv)
{
    FILE *list;
    char path[4096];
    if (argc != 2) {
        fprintf(stderr, "usage: fuzz_files LIST (one file path per line)\n");
        return 2;
    }
    list = fopen(argv[1], "r");
    if (!list) {
        fprintf(stderr, "fuzz_files: %s: cannot open\n", argv[1]);
        return 1;
    }
    while (fgets(path, sizeof path, list)) {
        size_t size = 0, len = strlen(path);
        unsigned char *data;
        brdfz_archive *arc;
        brdfz_error err;
        brdfz_result r;
        while (len && (path[len - 1] == '\n' || path[len - 1] == '\r'))
            path[--len] = '\0';
        if (!len)
            continue;
        data = read_all(path, &size);
        if (!data) {
            fprintf(stderr, "fuzz_files: %s: cannot read\n", path);
            return 1;
        }
        r = brdfz_open_memory(data, size, NULL, &arc, &err);
        free(data); /* the archive must not keep pointers into the caller's bytes */
        if (r == BRDFZ_OK) {
            exercise(arc);
            brdfz_close(arc);
        } else if (arc != NULL || strlen(err.message) == 0 || strchr(err.message, '\n')) {
            abort(); /* a failure leaves nothing and says why in one line */
        }
        printf("%s %s\n", brdfz_result_name(r), path);
    }
    fclose(list);
    return 0;
}
