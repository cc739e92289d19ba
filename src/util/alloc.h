/* alloc.h -- every allocation phongd makes goes through here.
 *
 * One wrapper so that a test can make the Nth allocation fail and check that
 * each path answers cleanly (500/503) and leaks nothing, as Lua's ltests and
 * curl's torture tests do. cJSON and libpng are routed here too (scene.c and
 * pngout.c install the hooks). Behaves exactly like malloc/calloc/realloc/free
 * otherwise; mem_free(NULL) is a no-op.
 */
#ifndef PHONGD_ALLOC_H
#define PHONGD_ALLOC_H

#include <stddef.h>

void *mem_alloc(size_t size);
void *mem_calloc(size_t count, size_t size); /* NULL on count * size overflow */
void *mem_realloc(void *ptr, size_t size);   /* on failure ptr is untouched */
void mem_free(void *ptr);

/* Test hook: the allocation after the next n succeed fails (n = 0: the very
 * next one), once; a negative n switches failure injection off. Also set at
 * start-up from the environment variable PHONGD_FAIL_ALLOC=n (see mem_init_from_env). */
void mem_fail_after(long n);
void mem_init_from_env(void);

#endif
