/* body.c -- the bounded byte buffer (see body.h). */
#include "util/body.h"

#include <stdint.h>
#include <string.h>
#include <sys/mman.h>

#include "util/alloc.h"

#define HUGE_PAGE ((size_t)2 << 20)

void body_advise_huge(void *p, size_t n)
{
#ifdef MADV_HUGEPAGE
    if (n < BODY_HUGE_MIN) return;
    uintptr_t a = ((uintptr_t)p + HUGE_PAGE - 1) & ~(uintptr_t)(HUGE_PAGE - 1);
    uintptr_t e = ((uintptr_t)p + n) & ~(uintptr_t)(HUGE_PAGE - 1);
    /* advice only: where the kernel has no huge pages it changes nothing */
    if (e > a) (void)madvise((void *)a, e - a, MADV_HUGEPAGE);
#else
    (void)p;
    (void)n;
#endif
}

void body_init(struct body *b, size_t limit)
{
    b->data = NULL;
    b->len = 0;
    b->cap = 0;
    b->limit = limit;
}

char *body_reserve(struct body *b, size_t n, enum body_result *res)
{
    if (res) *res = BODY_OK;
    if (n > b->limit || b->len > b->limit - n) {
        if (res) *res = BODY_TOO_LARGE;
        return NULL;
    }
    size_t need = b->len + n + 1; /* + the NUL; cannot overflow: len + n <= limit */
    if (need < b->len + n) {      /* limit == SIZE_MAX and len + n == SIZE_MAX */
        if (res) *res = BODY_TOO_LARGE;
        return NULL;
    }
    if (need > b->cap) {
        size_t cap = b->cap ? b->cap : 256;
        while (cap < need) cap = cap > SIZE_MAX / 2 ? need : cap * 2;
        /* never more than the limit can use */
        if (b->limit < SIZE_MAX && cap > b->limit + 1) cap = b->limit + 1;
        if (cap < need) cap = need;
        char *p = mem_realloc(b->data, cap);
        if (!p) {
            if (res) *res = BODY_NOMEM;
            return NULL;
        }
        b->data = p;
        b->cap = cap;
        body_advise_huge(p, cap);
    }
    return b->data + b->len;
}

void body_commit(struct body *b, size_t n)
{
    b->len += n;
    b->data[b->len] = '\0';
}

enum body_result body_append(struct body *b, const void *data, size_t n)
{
    enum body_result res;
    if (n == 0) return BODY_OK;
    char *p = body_reserve(b, n, &res);
    if (!p) return res;
    memcpy(p, data, n);
    body_commit(b, n);
    return BODY_OK;
}

char *body_take(struct body *b, size_t *len)
{
    char *p = b->data;
    *len = p ? b->len : 0;
    b->data = NULL;
    b->len = 0;
    b->cap = 0;
    return p;
}

void body_free(struct body *b)
{
    mem_free(b->data);
    b->data = NULL;
    b->len = 0;
    b->cap = 0;
}
