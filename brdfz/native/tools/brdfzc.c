/* brdfzc: the command-line face of libbrdfz.
 *
 *   brdfzc info [--json] FILE      the archive's entries, one per line (--json: all the library reads)
 *   brdfzc eval FILE ENTRY [PAIR]  f_r ("r g b", 1/sr) of a mainnet entry at the direction pair of six
 *                                  numbers, or at each "wi.x wi.y wi.z wo.x wo.y wo.z" line of stdin
 *   brdfzc --help | --version | COMMAND --help
 *
 * FILE "-" reads the archive from stdin. Errors: one line on stderr naming the file and the problem,
 * exit status 1; a command line it cannot use: the usage on stderr, exit status 2. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <fcntl.h>
#include <io.h>
#endif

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
    brdfz_format_version(arc, &major, &minor);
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
    brdfz_format_version(arc, &major, &minor);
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

static const char USAGE[] =
    "usage: brdfzc info [--json] FILE\n"
    "       brdfzc eval FILE ENTRY [WI.X WI.Y WI.Z WO.X WO.Y WO.Z]\n"
    "       brdfzc --help | --version | COMMAND --help\n";

static const char HELP[] =
    "\n"
    "Reads .brdfz archives (formats 1.x and 2.x) with libbrdfz.\n"
    "\n"
    "commands:\n"
    "  info   list the entries of an archive (--json: everything the library reads)\n"
    "  eval   f_r of a mainnet entry at direction pairs\n"
    "\n"
    "FILE \"-\" reads the archive from stdin. Errors: one line on stderr, \"brdfzc: FILE: CATEGORY:\n"
    "message\", exit status 1; a command line brdfzc cannot use: exit status 2.\n"
    "\n"
    "  -h, --help   this help; brdfzc COMMAND --help: that command's\n"
    "  --version    the versions of brdfzc and of the libbrdfz it runs with\n";

static const char INFO_HELP[] =
    "usage: brdfzc info [--json] FILE\n"
    "\n"
    "Lists the entries of the archive FILE (\"-\": read it from stdin), one per line: index, kind,\n"
    "record bytes, name; a mainnet's dtype and widths; a latent's dimension, model name,\n"
    "correction=K (its stored Correction_Kind) and residual=DTYPE WIDTHS.\n"
    "\n"
    "  --json   everything the library reads, as one JSON object: the format version, and per entry\n"
    "           its name, kind, sizes, metadata, latent, weights (float32) or model bytes\n"
    "  -h, --help   this help\n";

static const char EVAL_HELP[] =
    "usage: brdfzc eval FILE ENTRY [WI.X WI.Y WI.Z WO.X WO.Y WO.Z]\n"
    "\n"
    "Evaluates the mainnet entry named ENTRY of the archive FILE and prints \"r g b\", f_r in 1/sr\n"
    "(linear RGB), per direction pair: the pair of the six numbers, or without them one pair per line\n"
    "of stdin, \"wi.x wi.y wi.z wo.x wo.y wo.z\". Directions are unit vectors in the local shading frame\n"
    "(z = the normal); f_r is 0 below the horizon. Every number must be finite. With FILE \"-\" the\n"
    "archive comes from stdin, so the pair must be given as the six numbers.\n"
    "\n"
    "  -h, --help   this help\n";

static const char *const COMPONENT[6] = {"wi.x", "wi.y", "wi.z", "wo.x", "wo.y", "wo.z"};

/* A number at s, its end in *end; 0 if there is none (*end = s). Underflow to a subnormal or zero
 * is a number; overflow gives infinity, which the caller rejects with NaN and the infinities. */
static int number(const char *s, float *v, char **end)
{
    *v = strtof(s, end);
    return *end != s;
}

static int usage_error(const char *fmt, const char *arg)
{
    fputs("brdfzc: ", stderr);
    fprintf(stderr, fmt, arg);
    fprintf(stderr, "\n%s", USAGE);
    return 2;
}

static int eval(const brdfz_archive *arc, const char *path, const char *name, char **args)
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
    if (args) { /* one pair, from the command line */
        float v[6];
        int k;
        for (k = 0; k < 6; k++) {
            char *q;
            if (!number(args[k], &v[k], &q) || *q) {
                fprintf(stderr, "brdfzc: %s: argument %s: not a number: '%s'\n", path, COMPONENT[k], args[k]);
                return 1;
            }
            if (!isfinite(v[k])) {
                fprintf(stderr, "brdfzc: %s: argument %s: not a finite float32 value: '%s'\n", path, COMPONENT[k],
                        args[k]);
                return 1;
            }
        }
        if (brdfz_mainnet_eval(net, v, v + 3, 1, rgb, &err) != BRDFZ_OK)
            return fail(path, &err);
        printf("%.9g %.9g %.9g\n", (double)rgb[0], (double)rgb[1], (double)rgb[2]);
        return fflush(stdout) == 0 ? 0 : 1;
    }
    while (!done) {
        if (fgets(buf, sizeof buf, stdin)) {
            char *p = buf, *q;
            float v[6];
            int k;
            line++;
            for (k = 0; k < 6; k++) {
                if (!number(p, &v[k], &q))
                    break;
                if (!isfinite(v[k])) {
                    const char *text = p + strspn(p, " \t");
                    fprintf(stderr, "brdfzc: %s: stdin line %zu: %s: not a finite float32 value: '%.*s'\n", path,
                            line, COMPONENT[k], (int)(q - text < 64 ? q - text : 64), text);
                    return 1;
                }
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

/* The archive from stdin: all of it (one byte over the 1 GiB of spec section 12 is enough for the
 * library to report the limit), then brdfz_open_memory. */
static brdfz_result open_stdin(brdfz_archive **arc, brdfz_error *err)
{
    const size_t limit = ((size_t)1 << 30) + 1;
    size_t len = 0, cap = 0, got;
    unsigned char *buf = NULL;
    brdfz_result r;
#ifdef _WIN32
    _setmode(_fileno(stdin), _O_BINARY);
#endif
    do {
        if (len == cap) {
            size_t bigger = cap ? (cap > limit / 2 ? limit : 2 * cap) : 65536;
            unsigned char *p = (unsigned char *)realloc(buf, bigger);
            if (!p) {
                free(buf);
                err->code = BRDFZ_OUT_OF_MEMORY;
                snprintf(err->message, sizeof err->message, "out of memory reading stdin");
                return err->code;
            }
            buf = p;
            cap = bigger;
        }
        got = fread(buf + len, 1, cap - len, stdin);
        len += got;
    } while (got && len < limit);
    if (ferror(stdin)) {
        free(buf);
        err->code = BRDFZ_IO;
        snprintf(err->message, sizeof err->message, "cannot read stdin");
        return err->code;
    }
    r = brdfz_open_memory(buf, len, NULL, arc, err);
    free(buf);
    return r;
}

int main(int argc, char **argv)
{
    brdfz_archive *arc;
    brdfz_error err;
    const char *cmd, *path, *label, *help;
    char *pos[8];
    int i, npos = 0, as_json = 0, options_done = 0, rc;
    if (argc < 2) {
        fputs(USAGE, stderr);
        return 2;
    }
    cmd = argv[1];
    if (strcmp(cmd, "--help") == 0 || strcmp(cmd, "-h") == 0) {
        printf("%s%s", USAGE, HELP);
        return 0;
    }
    if (strcmp(cmd, "--version") == 0) {
        printf("brdfzc %s (libbrdfz %s)\n", BRDFZ_VERSION_STRING, brdfz_version_string());
        return 0;
    }
    if (strcmp(cmd, "info") == 0)
        help = INFO_HELP;
    else if (strcmp(cmd, "eval") == 0)
        help = EVAL_HELP;
    else
        return usage_error(cmd[0] == '-' ? "unknown option '%s'" : "unknown command '%s'", cmd);
    for (i = 2; i < argc; i++) {
        const char *a = argv[i];
        char *end;
        float v;
        if (!options_done && a[0] == '-' && a[1] != '\0') {
            if (strcmp(a, "--") == 0) {
                options_done = 1;
                continue;
            }
            if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
                fputs(help, stdout);
                return 0;
            }
            if (help == INFO_HELP && strcmp(a, "--json") == 0) {
                as_json = 1;
                continue;
            }
            if (help != EVAL_HELP || !number(a, &v, &end) || *end) /* eval: "-0.6" is a number */
                return usage_error("unknown option '%s'", a);
        }
        if (npos == 8)
            return usage_error("too many arguments (from '%s')", a);
        pos[npos++] = argv[i];
    }
    if (help == INFO_HELP && npos != 1)
        return usage_error("%s", npos ? "info takes one FILE" : "info needs a FILE");
    if (help == EVAL_HELP && npos != 2 && npos != 8)
        return usage_error("%s", "eval takes FILE ENTRY, then the six numbers of one pair or none");
    path = pos[0];
    label = strcmp(path, "-") == 0 ? "(stdin)" : path;
    if (help == EVAL_HELP && npos == 2 && label != path)
        return usage_error("%s", "eval -: the archive comes from stdin, so give the direction pair as six numbers");
    if ((label != path ? open_stdin(&arc, &err) : brdfz_open_file(path, NULL, &arc, &err)) != BRDFZ_OK)
        return fail(label, &err);
    if (help == INFO_HELP)
        rc = as_json ? info_json(arc, label) : info(arc, label);
    else
        rc = eval(arc, label, pos[1], npos == 8 ? pos + 2 : NULL);
    brdfz_close(arc);
    return rc;
}
