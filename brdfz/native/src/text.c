/* UTF-8 well-formedness and the rules of entry names and model names (spec sections 2, 4, 5.2). */
#include <stdio.h>

#include "internal.h"

/* Decode one scalar at s[0..n); returns its byte length, 0 if the sequence is malformed. */
static size_t utf8_next(const uint8_t *s, size_t n, uint32_t *cp)
{
    uint8_t c = s[0];
    size_t len, i;
    uint32_t v, min;
    if (c < 0x80) {
        *cp = c;
        return 1;
    }
    if (c >= 0xC2 && c <= 0xDF)
        len = 2, v = c & 0x1Fu, min = 0x80;
    else if (c >= 0xE0 && c <= 0xEF)
        len = 3, v = c & 0x0Fu, min = 0x800;
    else if (c >= 0xF0 && c <= 0xF4)
        len = 4, v = c & 0x07u, min = 0x10000;
    else
        return 0;
    if (n < len)
        return 0;
    for (i = 1; i < len; i++) {
        if ((s[i] & 0xC0) != 0x80)
            return 0;
        v = (v << 6) | (s[i] & 0x3Fu);
    }
    if (v < min || v > 0x10FFFF || (v >= 0xD800 && v <= 0xDFFF))
        return 0;
    *cp = v;
    return len;
}

int bz_utf8_valid(const uint8_t *s, size_t n, size_t *bad_at)
{
    size_t i = 0;
    while (i < n) {
        uint32_t cp;
        size_t len;
        if (s[i] < 0x80) {
            i++;
            continue;
        }
        len = utf8_next(s + i, n - i, &cp);
        if (!len) {
            if (bad_at)
                *bad_at = i;
            return 0;
        }
        i += len;
    }
    return 1;
}

int bz_utf8_control(const uint8_t *s, size_t n, uint32_t *code)
{
    size_t i = 0;
    while (i < n) {
        uint32_t cp = 0;
        size_t len = utf8_next(s + i, n - i, &cp);
        if (!len)
            return 0;
        if (cp < 0x20 || (cp >= 0x7F && cp <= 0x9F)) {
            *code = cp;
            return 1;
        }
        i += len;
    }
    return 0;
}

const char *bz_model_name_problem(const uint8_t *s, size_t n, char *buf, size_t bufsize)
{
    uint32_t cp;
    if (!bz_utf8_valid(s, n, NULL))
        return "not valid UTF-8";
    if (bz_utf8_control(s, n, &cp)) {
        snprintf(buf, bufsize, "control character U+%04X", (unsigned)cp);
        return buf;
    }
    return NULL;
}

const char *bz_name_problem(const uint8_t *s, size_t n, char *buf, size_t bufsize)
{
    const char *why = bz_model_name_problem(s, n, buf, bufsize);
    size_t i, start = 0;
    if (why)
        return why;
    for (i = 0; i < n; i++)
        if (s[i] == '\\')
            return "backslash";
    if (n && s[0] == '/')
        return "leading '/'";
    for (i = 0; i <= n; i++) {
        if (i == n || s[i] == '/') {
            size_t len = i - start;
            if (len == 0)
                return "empty path component";
            if (len == 1 && s[start] == '.')
                return "path component '.'";
            if (len == 2 && s[start] == '.' && s[start + 1] == '.')
                return "path component '..'";
            start = i + 1;
        }
    }
    return NULL;
}
