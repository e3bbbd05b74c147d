/* Result names and the error record every call fills. */
#include <stdarg.h>
#include <stdio.h>

#include "internal.h"

const char *brdfz_result_name(brdfz_result result)
{
    switch (result) {
    case BRDFZ_OK: return "ok";
    case BRDFZ_BAD_MAGIC: return "bad_magic";
    case BRDFZ_TRUNCATED: return "truncated";
    case BRDFZ_UNSUPPORTED_VERSION: return "unsupported_version";
    case BRDFZ_CHECKSUM: return "checksum";
    case BRDFZ_RESERVED_BIT: return "reserved_bit";
    case BRDFZ_LIMIT: return "limit";
    case BRDFZ_UNKNOWN_KIND: return "unknown_kind";
    case BRDFZ_INVALID_FIELD: return "invalid_field";
    case BRDFZ_TRAILING_DATA: return "trailing_data";
    case BRDFZ_COMPRESSION: return "compression";
    case BRDFZ_METADATA: return "metadata";
    case BRDFZ_MODEL_HASH: return "model_hash";
    case BRDFZ_IO: return "io";
    case BRDFZ_OUT_OF_MEMORY: return "out_of_memory";
    case BRDFZ_BAD_ARGUMENT: return "bad_argument";
    case BRDFZ_NOT_FOUND: return "not_found";
    }
    return "unknown_result";
}

brdfz_result bz_fail(brdfz_error *error, brdfz_result code, int32_t entry, int64_t offset, const char *fmt, ...)
{
    if (error) {
        va_list ap;
        error->code = code;
        error->entry = entry;
        error->offset = offset;
        va_start(ap, fmt);
        vsnprintf(error->message, sizeof error->message, fmt, ap);
        va_end(ap);
    }
    return code;
}

brdfz_result bz_ok(brdfz_error *error)
{
    if (error) {
        error->code = BRDFZ_OK;
        error->entry = -1;
        error->offset = -1;
        error->message[0] = '\0';
    }
    return BRDFZ_OK;
}
