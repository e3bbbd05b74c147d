/* A strict JSON (RFC 8259) reader that validates brdfz metadata as it parses (spec section 9.1):
 * UTF-8 without a byte-order mark, no duplicate member names (compared after unescaping), no NaN or
 * Infinity, no number outside the finite binary64 range, at most 32 levels of nesting, and the
 * rules of spec/metadata.schema.json. Nothing is built: the text is walked once, with the member
 * names of the open objects kept on a stack to find duplicates. Syntax errors take precedence over
 * schema violations (the first of which is remembered), as a parse-then-validate reader reports. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"
#include "json_limits.h"

typedef enum schema {
    SC_ANY,      /* any JSON value (extra, encoder settings) */
    SC_OBJECT,   /* a metadata object: the members below only */
    SC_ENCODER,  /* object: name and version strings of at most 255 characters, anything else */
    SC_ERRORS,   /* object of numbers; table_rmse_log and table_mae_log >= 0 */
    SC_STR255,
    SC_STR4096,
    SC_FORMAT,   /* ^[a-z0-9][a-z0-9._-]{0,31}$ */
    SC_NUMBER,
    SC_NUMBER_MIN0
} schema;

typedef struct key_ref {
    size_t off, len;
    const uint8_t *p;
} key_ref;

typedef struct parser {
    const bz_alloc *a;
    const uint8_t *s;
    size_t n, pos;
    int max_depth;
    char *why;
    size_t why_size;
    int failed, oom;
    int schema_failed;
    char schema_why[260];
    uint8_t *buf; /* decoded strings: the keys of open objects, then the current string */
    size_t buf_len, buf_cap;
    key_ref *keys;
    size_t n_keys, keys_cap;
    char path[96]; /* where a schema violation is, "errors.psnr_db" */
} parser;

static void fail(parser *p, const char *fmt, const char *arg)
{
    if (!p->failed) {
        p->failed = 1;
        snprintf(p->why, p->why_size, fmt, arg);
    }
}

static void syntax(parser *p, const char *what)
{
    char at[120];
    snprintf(at, sizeof at, "not valid JSON (%s at byte %zu)", what, p->pos);
    fail(p, "%s", at);
}

static void violation(parser *p, const char *fmt, const char *arg)
{
    if (!p->schema_failed) {
        char msg[150];
        p->schema_failed = 1;
        snprintf(msg, sizeof msg, fmt, arg);
        snprintf(p->schema_why, sizeof p->schema_why, "%s: %s", p->path[0] ? p->path : "(top level)", msg);
    }
}

static int grow(parser *p, void **ptr, size_t *cap, size_t need, size_t item)
{
    size_t cap2 = *cap ? *cap : 64;
    void *q;
    if (need <= *cap)
        return 1;
    while (cap2 < need)
        cap2 *= 2;
    q = bz_calloc(p->a, cap2, item);
    if (!q) {
        p->oom = p->failed = 1;
        return 0;
    }
    if (*ptr)
        memcpy(q, *ptr, *cap * item);
    bz_free(p->a, *ptr);
    *ptr = q;
    *cap = cap2;
    return 1;
}

static int put(parser *p, const uint8_t *bytes, size_t n)
{
    if (n == 0)
        return 1; /* p->buf may still be NULL, and memcpy(NULL, ., 0) is undefined */
    if (!grow(p, (void **)&p->buf, &p->buf_cap, p->buf_len + n, 1))
        return 0;
    memcpy(p->buf + p->buf_len, bytes, n);
    p->buf_len += n;
    return 1;
}

static void skip_ws(parser *p)
{
    while (p->pos < p->n) {
        uint8_t c = p->s[p->pos];
        if (c != ' ' && c != '\t' && c != '\n' && c != '\r')
            break;
        p->pos++;
    }
}

static int hex4(parser *p, uint32_t *v)
{
    size_t i;
    *v = 0;
    if (p->n - p->pos < 4)
        return 0;
    for (i = 0; i < 4; i++) {
        uint8_t c = p->s[p->pos + i];
        uint32_t d;
        if (c >= '0' && c <= '9')
            d = c - '0';
        else if (c >= 'a' && c <= 'f')
            d = c - 'a' + 10u;
        else if (c >= 'A' && c <= 'F')
            d = c - 'A' + 10u;
        else
            return 0;
        *v = *v * 16 + d;
    }
    p->pos += 4;
    return 1;
}

static int put_utf8(parser *p, uint32_t cp)
{
    uint8_t b[4];
    size_t n;
    if (cp < 0x80)
        b[0] = (uint8_t)cp, n = 1;
    else if (cp < 0x800)
        b[0] = (uint8_t)(0xC0 | (cp >> 6)), b[1] = (uint8_t)(0x80 | (cp & 0x3F)), n = 2;
    else if (cp < 0x10000)
        b[0] = (uint8_t)(0xE0 | (cp >> 12)), b[1] = (uint8_t)(0x80 | ((cp >> 6) & 0x3F)),
        b[2] = (uint8_t)(0x80 | (cp & 0x3F)), n = 3;
    else
        b[0] = (uint8_t)(0xF0 | (cp >> 18)), b[1] = (uint8_t)(0x80 | ((cp >> 12) & 0x3F)),
        b[2] = (uint8_t)(0x80 | ((cp >> 6) & 0x3F)), b[3] = (uint8_t)(0x80 | (cp & 0x3F)), n = 4;
    return put(p, b, n);
}

/* A string at p->pos (the opening quote), decoded onto the end of p->buf; *chars counts code points. */
static int parse_string(parser *p, size_t *chars)
{
    *chars = 0;
    p->pos++;
    for (;;) {
        size_t start = p->pos;
        while (p->pos < p->n && p->s[p->pos] != '"' && p->s[p->pos] != '\\' && p->s[p->pos] >= 0x20) {
            if ((p->s[p->pos] & 0xC0) != 0x80)
                (*chars)++;
            p->pos++;
        }
        if (!put(p, p->s + start, p->pos - start))
            return 0;
        if (p->pos >= p->n) {
            syntax(p, "unterminated string");
            return 0;
        }
        if (p->s[p->pos] == '"') {
            p->pos++;
            return 1;
        }
        if (p->s[p->pos] < 0x20) {
            syntax(p, "control character in a string");
            return 0;
        }
        p->pos++; /* the backslash */
        if (p->pos >= p->n) {
            syntax(p, "unterminated string");
            return 0;
        } else {
            uint8_t c = p->s[p->pos++], out;
            uint32_t cp, lo;
            switch (c) {
            case '"': out = '"'; break;
            case '\\': out = '\\'; break;
            case '/': out = '/'; break;
            case 'b': out = '\b'; break;
            case 'f': out = '\f'; break;
            case 'n': out = '\n'; break;
            case 'r': out = '\r'; break;
            case 't': out = '\t'; break;
            case 'u':
                if (!hex4(p, &cp)) {
                    syntax(p, "invalid \\u escape");
                    return 0;
                }
                if (cp >= 0xD800 && cp <= 0xDBFF && p->n - p->pos >= 6 && p->s[p->pos] == '\\' &&
                    p->s[p->pos + 1] == 'u') {
                    size_t back = p->pos;
                    p->pos += 2;
                    if (hex4(p, &lo) && lo >= 0xDC00 && lo <= 0xDFFF)
                        cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
                    else
                        p->pos = back;
                }
                if (cp >= 0xD800 && cp <= 0xDFFF)
                    violation(p, "%s", "string holds a lone surrogate");
                (*chars)++;
                if (!put_utf8(p, cp))
                    return 0;
                continue;
            default:
                p->pos--;
                syntax(p, "invalid escape");
                return 0;
            }
            (*chars)++;
            if (!put(p, &out, 1))
                return 0;
        }
    }
}

/* A number at p->pos; whether it is negative and nonzero in binary64. Overflow is an error. */
static int parse_number(parser *p, int *negative_nonzero)
{
    size_t start = p->pos, int_start, int_end, frac_start, frac_end, ni, total, v;
    long long e10 = 0, point;
    int neg = 0, esign = 1;
    if (p->s[p->pos] == '-')
        neg = 1, p->pos++;
    int_start = p->pos;
    if (p->pos < p->n && p->s[p->pos] == '0') {
        p->pos++;
    } else if (p->pos < p->n && p->s[p->pos] >= '1' && p->s[p->pos] <= '9') {
        while (p->pos < p->n && p->s[p->pos] >= '0' && p->s[p->pos] <= '9')
            p->pos++;
    } else {
        syntax(p, "bad number");
        return 0;
    }
    int_end = frac_start = frac_end = p->pos;
    if (p->pos < p->n && p->s[p->pos] == '.') {
        frac_start = ++p->pos;
        while (p->pos < p->n && p->s[p->pos] >= '0' && p->s[p->pos] <= '9')
            p->pos++;
        frac_end = p->pos;
        if (frac_end == frac_start) {
            syntax(p, "bad number");
            return 0;
        }
    }
    if (p->pos < p->n && (p->s[p->pos] == 'e' || p->s[p->pos] == 'E')) {
        size_t es;
        p->pos++;
        if (p->pos < p->n && (p->s[p->pos] == '+' || p->s[p->pos] == '-'))
            esign = p->s[p->pos++] == '-' ? -1 : 1;
        es = p->pos;
        while (p->pos < p->n && p->s[p->pos] >= '0' && p->s[p->pos] <= '9') {
            if (e10 < 1000000000LL) /* saturate: far beyond both thresholds */
                e10 = e10 * 10 + (p->s[p->pos] - '0');
            p->pos++;
        }
        if (p->pos == es) {
            syntax(p, "bad number");
            return 0;
        }
    }
    /* the digits of the integer and the fraction as one sequence; value = 0.DIGITS x 10^E once
     * the leading zeros are dropped */
    ni = int_end - int_start;
    total = ni + (frac_end - frac_start);
#define DIGIT(k) ((k) < ni ? p->s[int_start + (k)] : p->s[frac_start + (k) - ni])
    point = (long long)ni;
    for (v = 0; v < total && DIGIT(v) == '0'; v++)
        point--;
    *negative_nonzero = 0;
    if (v < total) {
        long long E = point + esign * e10;
        int over, zero;
        if (E > BZ_OVERFLOW_E || E < BZ_UNDERFLOW_E) {
            over = E > BZ_OVERFLOW_E;
            zero = !over;
        } else {
            /* E is one of the two thresholds' exponents: compare the digits */
            const char *t = E == BZ_OVERFLOW_E ? BZ_OVERFLOW_DIGITS : BZ_UNDERFLOW_DIGITS;
            size_t tn = strlen(t), w;
            int c = 0;
            for (w = 0; c == 0 && (v + w < total || w < tn); w++) {
                int a = v + w < total ? DIGIT(v + w) : '0', b = w < tn ? t[w] : '0';
                c = a < b ? -1 : a > b;
            }
            over = E == BZ_OVERFLOW_E && c >= 0;
            zero = E == BZ_UNDERFLOW_E && c <= 0;
        }
        if (over) {
            char num[24];
            size_t len = p->pos - start < 20 ? p->pos - start : 20;
            memcpy(num, p->s + start, len);
            num[len] = '\0';
            fail(p, "number %s... overflows binary64", num);
            return 0;
        }
        *negative_nonzero = neg && !zero;
    }
#undef DIGIT
    return 1;
}

static int parse_value(parser *p, schema sc, int depth);

static int expect_literal(parser *p, const char *lit)
{
    size_t n = strlen(lit);
    if (p->n - p->pos >= n && memcmp(p->s + p->pos, lit, n) == 0) {
        p->pos += n;
        return 1;
    }
    return 0;
}

static int cmp_keys(const void *x, const void *y)
{
    const key_ref *a = (const key_ref *)x, *b = (const key_ref *)y;
    size_t n = a->len < b->len ? a->len : b->len;
    int c = memcmp(a->p, b->p, n);
    if (c)
        return c;
    return a->len < b->len ? -1 : a->len > b->len;
}

static schema member_schema(parser *p, schema sc, const uint8_t *key, size_t len)
{
#define IS(k) (len == sizeof(k) - 1 && memcmp(key, k, len) == 0)
    if (sc == SC_OBJECT) {
        if (IS("source_file")) return SC_STR255;
        if (IS("source_format")) return SC_FORMAT;
        if (IS("description")) return SC_STR4096;
        if (IS("encoder")) return SC_ENCODER;
        if (IS("errors")) return SC_ERRORS;
        if (IS("extra")) return SC_ANY;
        {
            char name[64];
            size_t n = len < 40 ? len : 40;
            memcpy(name, key, n);
            name[n] = '\0';
            violation(p, "unknown member '%s' (put it under 'extra')", name);
        }
        return SC_ANY;
    }
    if (sc == SC_ENCODER)
        return IS("name") || IS("version") ? SC_STR255 : SC_ANY;
    if (sc == SC_ERRORS)
        return IS("table_rmse_log") || IS("table_mae_log") ? SC_NUMBER_MIN0 : SC_NUMBER;
    return SC_ANY;
#undef IS
}

static void want_type(parser *p, schema sc, const char *got)
{
    const char *want = NULL;
    switch (sc) {
    case SC_OBJECT: case SC_ENCODER: case SC_ERRORS: want = "object"; break;
    case SC_STR255: case SC_STR4096: case SC_FORMAT: want = "string"; break;
    case SC_NUMBER: case SC_NUMBER_MIN0: want = "number"; break;
    case SC_ANY: return;
    }
    if (strcmp(want, got) != 0) {
        char msg[64];
        snprintf(msg, sizeof msg, "expected %s, got %s", want, got);
        violation(p, "%s", msg);
    }
}

static int parse_object(parser *p, schema sc, int depth)
{
    size_t keys_base = p->n_keys, buf_base = p->buf_len, path_len = strlen(p->path), i;
    int ok = 1;
    want_type(p, sc, "object");
    if (sc != SC_OBJECT && sc != SC_ENCODER && sc != SC_ERRORS)
        sc = SC_ANY;
    p->pos++;
    skip_ws(p);
    if (p->pos < p->n && p->s[p->pos] == '}') {
        p->pos++;
        return 1;
    }
    for (;;) {
        size_t chars, koff;
        schema child;
        skip_ws(p);
        if (p->pos >= p->n || p->s[p->pos] != '"') {
            syntax(p, "expected a member name");
            ok = 0;
            break;
        }
        koff = p->buf_len;
        if (!parse_string(p, &chars)) {
            ok = 0;
            break;
        }
        if (!grow(p, (void **)&p->keys, &p->keys_cap, p->n_keys + 1, sizeof(key_ref))) {
            ok = 0;
            break;
        }
        p->keys[p->n_keys].off = koff;
        p->keys[p->n_keys].len = p->buf_len - koff;
        p->n_keys++;
        skip_ws(p);
        if (p->pos >= p->n || p->s[p->pos] != ':') {
            syntax(p, "expected ':'");
            ok = 0;
            break;
        }
        p->pos++;
        skip_ws(p);
        child = member_schema(p, sc, p->buf + koff, p->buf_len - koff);
        /* the path names the member for messages (truncated when deep) */
        if (path_len + 2 + (p->buf_len - koff) < sizeof p->path) {
            if (path_len)
                p->path[path_len] = '.';
            memcpy(p->path + path_len + (path_len ? 1 : 0), p->buf + koff, p->buf_len - koff);
            p->path[path_len + (path_len ? 1 : 0) + (p->buf_len - koff)] = '\0';
        }
        if (!parse_value(p, child, depth + 1)) {
            ok = 0;
            break;
        }
        p->path[path_len] = '\0';
        skip_ws(p);
        if (p->pos < p->n && p->s[p->pos] == ',') {
            p->pos++;
            continue;
        }
        if (p->pos < p->n && p->s[p->pos] == '}') {
            p->pos++;
            break;
        }
        syntax(p, "expected ',' or '}'");
        ok = 0;
        break;
    }
    p->path[path_len] = '\0';
    if (ok && p->n_keys - keys_base > 1) {
        for (i = keys_base; i < p->n_keys; i++)
            p->keys[i].p = p->buf + p->keys[i].off;
        qsort(p->keys + keys_base, p->n_keys - keys_base, sizeof(key_ref), cmp_keys);
        for (i = keys_base + 1; i < p->n_keys; i++) {
            if (cmp_keys(&p->keys[i - 1], &p->keys[i]) == 0) {
                char name[64];
                size_t n = p->keys[i].len < 40 ? p->keys[i].len : 40;
                memcpy(name, p->keys[i].p, n);
                name[n] = '\0';
                fail(p, "duplicate object key '%s'", name);
                ok = 0;
                break;
            }
        }
    }
    p->n_keys = keys_base;
    p->buf_len = buf_base;
    return ok;
}

static int format_ok(const uint8_t *s, size_t n)
{
    size_t i;
    if (n < 1 || n > 32)
        return 0;
    for (i = 0; i < n; i++) {
        uint8_t c = s[i];
        int alnum = (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9');
        if (!alnum && (i == 0 || (c != '.' && c != '_' && c != '-')))
            return 0;
    }
    return 1;
}

static int parse_value(parser *p, schema sc, int depth)
{
    uint8_t c;
    skip_ws(p);
    if (p->pos >= p->n) {
        syntax(p, "expected a value");
        return 0;
    }
    c = p->s[p->pos];
    if ((c == '{' || c == '[') && depth > p->max_depth) {
        char lim[32];
        snprintf(lim, sizeof lim, "%d", p->max_depth);
        fail(p, "JSON nested deeper than %s levels", lim);
        return 0;
    }
    if (c == '{')
        return parse_object(p, sc, depth);
    if (c == '[') {
        want_type(p, sc, "array");
        p->pos++;
        skip_ws(p);
        if (p->pos < p->n && p->s[p->pos] == ']') {
            p->pos++;
            return 1;
        }
        for (;;) {
            if (!parse_value(p, SC_ANY, depth + 1))
                return 0;
            skip_ws(p);
            if (p->pos < p->n && p->s[p->pos] == ',') {
                p->pos++;
                continue;
            }
            if (p->pos < p->n && p->s[p->pos] == ']') {
                p->pos++;
                return 1;
            }
            syntax(p, "expected ',' or ']'");
            return 0;
        }
    }
    if (c == '"') {
        size_t chars, base = p->buf_len;
        if (!parse_string(p, &chars))
            return 0;
        want_type(p, sc, "string");
        if (sc == SC_STR255 && chars > 255)
            violation(p, "%s", "longer than 255 characters");
        if (sc == SC_STR4096 && chars > 4096)
            violation(p, "%s", "longer than 4096 characters");
        if (sc == SC_FORMAT && !format_ok(p->buf + base, p->buf_len - base))
            violation(p, "%s", "does not match ^[a-z0-9][a-z0-9._-]{0,31}$");
        p->buf_len = base;
        return 1;
    }
    if ((c == '-' && !(p->n - p->pos >= 2 && p->s[p->pos + 1] == 'I')) || (c >= '0' && c <= '9')) {
        int negative_nonzero;
        if (!parse_number(p, &negative_nonzero))
            return 0;
        want_type(p, sc, "number");
        if (sc == SC_NUMBER_MIN0 && negative_nonzero)
            violation(p, "%s", "below the minimum 0");
        return 1;
    }
    if (expect_literal(p, "true") || expect_literal(p, "false")) {
        want_type(p, sc, "boolean");
        return 1;
    }
    if (expect_literal(p, "null")) {
        want_type(p, sc, "null");
        return 1;
    }
    if (expect_literal(p, "NaN") || expect_literal(p, "Infinity") || expect_literal(p, "-Infinity")) {
        fail(p, "%s", c == 'N' ? "NaN is not JSON" : "Infinity is not JSON");
        return 0;
    }
    syntax(p, "unexpected character");
    return 0;
}

brdfz_result bz_json_metadata(const bz_alloc *a, const uint8_t *text, size_t size, int as_block,
                              bz_span **spans, size_t *count, char *why, size_t why_size)
{
    parser p;
    size_t bad, n_spans = 0, cap = 0;
    bz_span *list = NULL;
    brdfz_result r = BRDFZ_OK;

    memset(&p, 0, sizeof p);
    p.a = a, p.s = text, p.n = size, p.why = why, p.why_size = why_size;
    p.max_depth = BZ_MAX_JSON_DEPTH + (as_block ? 1 : 0);
    if (spans)
        *spans = NULL;
    if (count)
        *count = 0;
    if (!bz_utf8_valid(text, size, &bad)) {
        snprintf(why, why_size, "not valid UTF-8 (invalid sequence at byte %zu)", bad);
        return BRDFZ_METADATA;
    }
    skip_ws(&p);
    if (!as_block) {
        if (p.pos < p.n && p.s[p.pos] != '{')
            violation(&p, "%s", "metadata must be a JSON object");
        parse_value(&p, SC_OBJECT, 1);
    } else if (p.pos < p.n && p.s[p.pos] == '[') {
        p.pos++;
        skip_ws(&p);
        if (p.pos < p.n && p.s[p.pos] == ']') {
            p.pos++;
        } else {
            for (;;) {
                size_t start;
                skip_ws(&p);
                start = p.pos;
                if (p.pos < p.n && p.s[p.pos] != '{') {
                    char msg[64];
                    snprintf(msg, sizeof msg, "element [%zu]: metadata must be a JSON object", n_spans);
                    violation(&p, "%s", msg);
                }
                if (!parse_value(&p, SC_OBJECT, 2))
                    break;
                if (!grow(&p, (void **)&list, &cap, n_spans + 1, sizeof(bz_span)))
                    break;
                list[n_spans].start = start;
                list[n_spans].end = p.pos;
                n_spans++;
                skip_ws(&p);
                if (p.pos < p.n && p.s[p.pos] == ',') {
                    p.pos++;
                    continue;
                }
                if (p.pos < p.n && p.s[p.pos] == ']') {
                    p.pos++;
                    break;
                }
                syntax(&p, "expected ',' or ']'");
                break;
            }
        }
    } else {
        /* parse it anyway: a syntax error in it is reported before the type */
        violation(&p, "%s", "the metadata block must be a JSON array");
        parse_value(&p, SC_ANY, 1);
    }
    if (!p.failed) {
        skip_ws(&p);
        if (p.pos != p.n)
            syntax(&p, "extra data after the value");
    }
    if (p.oom)
        r = BRDFZ_OUT_OF_MEMORY;
    else if (p.failed)
        r = BRDFZ_METADATA;
    else if (p.schema_failed) {
        snprintf(why, why_size, "%s", p.schema_why);
        r = BRDFZ_METADATA;
    }
    bz_free(a, p.buf);
    bz_free(a, p.keys);
    if (r == BRDFZ_OK && spans) {
        *spans = list;
        *count = n_spans;
    } else {
        bz_free(a, list);
    }
    return r;
}
