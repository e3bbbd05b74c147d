/* A set of byte strings (entry names, model IDs, SHA-256 digests) for finding repeats in linear
 * time: 65,536 entries compared pairwise would be 2^31 comparisons. Open addressing over indices;
 * the keys stay where the caller keeps them. */
#include <string.h>

#include "byteset.h"

brdfz_result bz_byteset_init(const bz_alloc *a, bz_byteset *set, size_t count, bz_key_fn key_of, void *ctx)
{
    size_t cap = 16;
    while (cap < 2 * count)
        cap *= 2;
    set->slots = (int32_t *)bz_calloc(a, cap, sizeof(int32_t));
    if (!set->slots)
        return BRDFZ_OUT_OF_MEMORY;
    memset(set->slots, 0xff, cap * sizeof(int32_t)); /* -1: empty */
    set->mask = cap - 1;
    set->key_of = key_of;
    set->ctx = ctx;
    return BRDFZ_OK;
}

int32_t bz_byteset_insert(bz_byteset *set, int32_t index)
{
    size_t len, h = 2166136261u, i;
    const uint8_t *key = set->key_of(set->ctx, index, &len);
    for (i = 0; i < len; i++)
        h = (h ^ key[i]) * 16777619u;
    for (h &= set->mask;; h = (h + 1) & set->mask) {
        int32_t other = set->slots[h];
        size_t olen;
        const uint8_t *okey;
        if (other < 0) {
            set->slots[h] = index;
            return -1;
        }
        okey = set->key_of(set->ctx, other, &olen);
        if (olen == len && memcmp(okey, key, len) == 0)
            return other;
    }
}

void bz_byteset_free(const bz_alloc *a, bz_byteset *set)
{
    bz_free(a, set->slots);
    set->slots = NULL;
}
