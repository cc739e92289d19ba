/* alloc.h -- every allocation phongd makes goes through here.
 *
 * One wrapper so that a test can make the Nth allocation fail and check that
 * each path answers cleanly (500/503) and leaks nothing, as Lua's ltests and
 * curl's torture tests do. cJSON, zlib, ISA-L's state and OpenEXR are routed
 * here too (scene.c, pngout.c and exr.c install the hooks or allocate for them). Behaves exactly like malloc/calloc/realloc/free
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

/* Keeps freed blocks in the heap instead of returning them to the kernel:
 * glibc's defaults mmap every block over 128 KiB (an image's rows, its PNG,
 * a large body, a deflate stream) and unmap it on free, so that every
 * request paid its page faults again, and in a process with threads every
 * unmap costs a TLB shootdown on each core. With this, blocks up to 32 MiB
 * come from the heap, and the heap is trimmed only past 64 MiB free at its
 * top. Called once at start-up by each program (a no-op off glibc). */
void mem_keep_freed(void);

/* Gives the heaps' free memory back to the kernel (glibc's malloc_trim: the
 * free space at each heap's top, and the whole free pages inside it): what
 * mem_keep_freed() kept for the next request, once the daemon has been idle
 * long enough that no next request is expected soon. */
void mem_release_idle(void);

/* Makes every thread allocate from one heap, so that mem_release_idle() can
 * give all of it back: glibc's malloc_trim returns the free space at the top
 * of the main heap only, and the top of a per-thread heap goes back solely on
 * a free in that heap past the trim threshold, which mem_keep_freed() raises.
 * Without this a large request handled on a worker thread leaves its pages
 * resident after the release. Called at start-up, before any thread, by a
 * program that releases when idle (a no-op off glibc). */
void mem_one_heap(void);

#endif
