/* body.h -- a bounded, growable byte buffer (after curl's dynbuf).
 *
 *   struct body b;
 *   body_init(&b, limit);                  // nothing allocated yet
 *   if (body_append(&b, data, n) != BODY_OK) ...   // TOO_LARGE: over the limit
 *   char *p = body_take(&b, &len);         // caller owns p (mem_free); b is empty again
 *   body_free(&b);                         // safe at any point, and twice
 *
 * The buffer always keeps one spare byte holding a NUL after the data, so a
 * taken buffer can be used as a C string. Growth doubles, never past limit + 1.
 * A failed append leaves the buffer as it was.
 */
#ifndef PHONGD_BODY_H
#define PHONGD_BODY_H

#include <stddef.h>

enum body_result {
    BODY_OK,
    BODY_TOO_LARGE, /* the data would pass the limit: nothing appended */
    BODY_NOMEM      /* out of memory: nothing appended */
};

struct body {
    char *data;   /* NULL until the first append */
    size_t len;   /* bytes held */
    size_t cap;   /* bytes allocated (len + 1 <= cap when data != NULL) */
    size_t limit; /* len never exceeds this */
};

/* An empty buffer that will hold at most limit bytes. Allocates nothing. */
void body_init(struct body *b, size_t limit);

/* Appends n bytes. BODY_OK, BODY_TOO_LARGE (len + n > limit) or BODY_NOMEM. */
enum body_result body_append(struct body *b, const void *data, size_t n);

/* Makes room for n more bytes and returns a pointer to them (the caller
 * writes them, then calls body_commit(b, k) with k <= n), or NULL on
 * TOO_LARGE / NOMEM (*res says which, if res is not NULL). */
char *body_reserve(struct body *b, size_t n, enum body_result *res);
void body_commit(struct body *b, size_t n);

/* Hands the bytes over: returns the buffer (NUL-terminated, len bytes in *len;
 * caller frees with mem_free) and leaves b empty with the same limit. Returns
 * NULL with *len = 0 when nothing was ever appended. */
char *body_take(struct body *b, size_t *len);

/* Frees the bytes; b is empty afterwards (the limit is kept). */
void body_free(struct body *b);

/* Asks the kernel to back the n bytes at p (a block of at least
 * BODY_HUGE_MIN bytes; smaller ones are left alone) with 2 MiB pages when it
 * next faults them in. Blocks above glibc's mmap threshold (32 MiB in the
 * daemon) are fresh mappings on every request, and faulting them in by
 * 4 KiB pages costs one fault per page where 2 MiB pages cost one per 512
 * of them. body_reserve does this for every buffer it grows past that size.
 * Advice only: harmless where transparent huge pages are off. */
#define BODY_HUGE_MIN ((size_t)8 << 20)
void body_advise_huge(void *p, size_t n);

#endif
