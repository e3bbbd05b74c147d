/* make check: every golden vector of spec/vectors must open (its latents' residual networks read
 * and evaluate), every malformed one must fail with the category its manifest gives; plus the check
 * values of CRC-32 and SHA-256. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "brdfz.h"

uint32_t bz_crc32(uint32_t crc, const uint8_t *data, size_t size);
void bz_sha256(const uint8_t *data, size_t size, uint8_t out[32]);

static char *slurp(const char *path, size_t *size)
{
    FILE *f = fopen(path, "rb");
    char *buf;
    long n;
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    n = ftell(f);
    fseek(f, 0, SEEK_SET);
    buf = (char *)malloc((size_t)n + 1);
    if (buf && fread(buf, 1, (size_t)n, f) != (size_t)n) {
        free(buf);
        buf = NULL;
    }
    if (buf)
        buf[n] = '\0';
    fclose(f);
    if (size)
        *size = (size_t)n;
    return buf;
}

/* The string value after `"key": "` at or after p (the manifests are generated, one member per line). */
static const char *value_of(const char *p, const char *key, char *out, size_t cap)
{
    char pat[64];
    const char *q, *end;
    snprintf(pat, sizeof pat, "\"%s\": \"", key);
    q = strstr(p, pat);
    if (!q)
        return NULL;
    q += strlen(pat);
    end = strchr(q, '"');
    if (!end || (size_t)(end - q) >= cap)
        return NULL;
    memcpy(out, q, (size_t)(end - q));
    out[end - q] = '\0';
    return end;
}

/* A golden file's latent entries: a residual network exactly where Correction_Kind has bit 2,
 * each one evaluates to finite values. Returns the number of problems (printed). */
static int check_residuals(const brdfz_archive *arc, const char *file)
{
    static const double angles[6] = {0.1, 0.2, 0.3, 1.2, 1.0, 0.0};
    size_t i;
    int bad = 0;
    for (i = 0; i < brdfz_entry_count(arc); i++) {
        brdfz_latent z;
        const brdfz_mainnet *res;
        brdfz_error err;
        brdfz_result r;
        float rgb[6];
        int k;
        if (brdfz_get_latent(arc, i, &z, NULL) != BRDFZ_OK)
            continue;
        r = brdfz_get_residual(arc, i, &res, &err);
        if (r != (z.correction_kind & BRDFZ_CORRECTION_RESIDUAL ? BRDFZ_OK : BRDFZ_NOT_FOUND)) {
            printf("FAIL %s: entry %zu: correction kind %d, brdfz_get_residual: %s\n", file, i, z.correction_kind,
                   brdfz_result_name(r));
            bad++;
            continue;
        }
        if (r != BRDFZ_OK)
            continue;
        r = brdfz_residual_eval_angles(res, angles, 2, rgb, &err);
        for (k = 0; r == BRDFZ_OK && k < 6; k++)
            if (!(rgb[k] > -1e30f && rgb[k] < 1e30f))
                r = BRDFZ_INVALID_FIELD;
        if (r != BRDFZ_OK) {
            printf("FAIL %s: entry %zu: residual evaluation: %s\n", file, i, brdfz_result_name(r));
            bad++;
        }
    }
    return bad;
}

static int run(const char *dir, const char *manifest_name, int golden)
{
    char path[4096], file[512], want[64];
    char *manifest;
    const char *p;
    int failures = 0, count = 0;
    snprintf(path, sizeof path, "%s/%s", dir, manifest_name);
    manifest = slurp(path, NULL);
    if (!manifest) {
        fprintf(stderr, "check_vectors: %s: cannot read\n", path);
        return 1;
    }
    p = manifest;
    for (;;) {
        const char *next;
        brdfz_archive *arc;
        brdfz_error err;
        brdfz_result r;
        want[0] = '\0';
        if (!golden) {
            next = value_of(p, "error", want, sizeof want);
            if (!next)
                break;
            p = next;
        }
        next = value_of(p, "file", file, sizeof file);
        if (!next)
            break;
        p = next;
        snprintf(path, sizeof path, "%s/%s", dir, file);
        r = brdfz_open_file(path, NULL, &arc, &err);
        count++;
        if (golden && r != BRDFZ_OK) {
            printf("FAIL %s: %s: %s\n", file, brdfz_result_name(r), err.message);
            failures++;
        } else if (golden) {
            failures += check_residuals(arc, file);
        } else if (!golden && strcmp(brdfz_result_name(r), want) != 0) {
            printf("FAIL %s: %s, the manifest says %s (%s)\n", file, brdfz_result_name(r), want,
                   r == BRDFZ_OK ? "opened" : err.message);
            failures++;
        }
        brdfz_close(r == BRDFZ_OK ? arc : NULL);
    }
    free(manifest);
    printf("%s: %d files, %d failures\n", manifest_name, count, failures);
    return failures || count == 0;
}

int main(int argc, char **argv)
{
    static const uint8_t abc_sha[32] = {0xba, 0x78, 0x16, 0xbf, 0x8f, 0x01, 0xcf, 0xea, 0x41, 0x41, 0x40,
                                        0xde, 0x5d, 0xae, 0x22, 0x23, 0xb0, 0x03, 0x61, 0xa3, 0x96, 0x17,
                                        0x7a, 0x9c, 0xb4, 0x10, 0xff, 0x61, 0xf2, 0x00, 0x15, 0xad};
    uint8_t sha[32];
    int bad = 0;
    if (argc != 2) {
        fprintf(stderr, "usage: check_vectors spec/vectors\n");
        return 2;
    }
    if (bz_crc32(0, (const uint8_t *)"123456789", 9) != 0xCBF43926u) {
        printf("FAIL crc32 check value\n");
        bad = 1;
    }
    bz_sha256((const uint8_t *)"abc", 3, sha);
    if (memcmp(sha, abc_sha, 32) != 0) {
        printf("FAIL sha256 check value\n");
        bad = 1;
    }
    bad |= run(argv[1], "golden/manifest.json", 1);
    bad |= run(argv[1], "malformed/manifest.json", 0);
    return bad;
}
