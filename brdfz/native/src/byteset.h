/* A set of byte strings kept by the caller, for finding repeated names and digests. */
#ifndef BRDFZ_BYTESET_H
#define BRDFZ_BYTESET_H

#include "internal.h"

typedef const uint8_t *(*bz_key_fn)(void *ctx, int32_t index, size_t *len);

typedef struct bz_byteset {
    int32_t *slots;
    size_t mask;
    bz_key_fn key_of;
    void *ctx;
} bz_byteset;

/* Room for `count` keys. */
brdfz_result bz_byteset_init(const bz_alloc *a, bz_byteset *set, size_t count, bz_key_fn key_of, void *ctx);
/* Adds key `index`; returns the index of an equal key already there (and adds nothing), else -1. */
int32_t bz_byteset_insert(bz_byteset *set, int32_t index);
void bz_byteset_free(const bz_alloc *a, bz_byteset *set);

#endif
