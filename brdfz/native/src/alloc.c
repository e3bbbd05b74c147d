/* Allocation through the user's callbacks (brdfz_options), malloc/free by default. */
#include <stdlib.h>
#include <string.h>

#include "internal.h"

static void *default_alloc(void *user_data, size_t size)
{
    (void)user_data;
    return malloc(size);
}

static void default_free(void *user_data, void *ptr)
{
    (void)user_data;
    free(ptr);
}

void bz_alloc_init(bz_alloc *a, const brdfz_options *options)
{
    a->alloc = options && options->alloc ? options->alloc : default_alloc;
    a->free = options && options->free ? options->free : default_free;
    a->user_data = options ? options->user_data : NULL;
}

void *bz_malloc(const bz_alloc *a, size_t size)
{
    return a->alloc(a->user_data, size ? size : 1);
}

void *bz_calloc(const bz_alloc *a, size_t count, size_t size)
{
    void *p;
    size_t total;
    if (size && count > (size_t)-1 / size)
        return NULL;
    total = count * size;
    p = bz_malloc(a, total);
    if (p && total)
        memset(p, 0, total);
    return p;
}

void bz_free(const bz_alloc *a, void *ptr)
{
    if (ptr)
        a->free(a->user_data, ptr);
}
