/* alloc.c -- the allocation wrapper with a failure-injection hook (see alloc.h). */
#include "util/alloc.h"

#include <malloc.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdlib.h>

/* Allocations left before the injected failure; -1 = never fail. Atomic
 * because the daemon allocates from several threads. */
static atomic_long fail_countdown = -1;

static int should_fail(void)
{
    long n = atomic_load_explicit(&fail_countdown, memory_order_relaxed);
    while (n >= 0) {
        if (atomic_compare_exchange_weak(&fail_countdown, &n, n - 1)) return n == 0;
    }
    return 0;
}

void *mem_alloc(size_t size)
{
    if (should_fail()) return NULL;
    return malloc(size ? size : 1);
}

void *mem_calloc(size_t count, size_t size)
{
    if (size && count > SIZE_MAX / size) return NULL;
    if (should_fail()) return NULL;
    return calloc(count ? count : 1, size ? size : 1);
}

void *mem_realloc(void *ptr, size_t size)
{
    if (should_fail()) return NULL;
    return realloc(ptr, size ? size : 1);
}

void mem_free(void *ptr) { free(ptr); }

void mem_fail_after(long n) { atomic_store(&fail_countdown, n < 0 ? -1 : n); }

void mem_init_from_env(void)
{
    const char *s = getenv("PHONGD_FAIL_ALLOC");
    if (s && *s) mem_fail_after(strtol(s, NULL, 10));
}

void mem_keep_freed(void)
{
#ifdef __GLIBC__
    mallopt(M_MMAP_THRESHOLD, 32 << 20);
    mallopt(M_TRIM_THRESHOLD, 64 << 20);
#endif
}

void mem_release_idle(void)
{
#ifdef __GLIBC__
    malloc_trim(0);
#endif
}

void mem_one_heap(void)
{
#ifdef __GLIBC__
    mallopt(M_ARENA_MAX, 1);
#endif
}
