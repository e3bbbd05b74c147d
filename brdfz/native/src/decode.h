/* The readers of the two major versions, called by brdfz_open_memory (archive.c) on a file whose
 * header names that major version. Each fills the archive's entries (spec 13.3 / appendix A),
 * through the shared passes of archive_internal.h. */
#ifndef BRDFZ_DECODE_H
#define BRDFZ_DECODE_H

#include "archive_internal.h"

brdfz_result bz_decode_v2(brdfz_archive *arc, const uint8_t *data, size_t size, brdfz_error *error);
brdfz_result bz_decode_v1(brdfz_archive *arc, const uint8_t *data, size_t size, brdfz_error *error);

#endif
