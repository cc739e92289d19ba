/* problem.h -- RFC 9457 problem details: the one way phongd reports an error.
 *
 * A function that can fail takes a `struct problem *` and fills it with the
 * first failure; later failures never overwrite it (problem_set() is a no-op
 * once status is set). The HTTP layer turns it into application/problem+json,
 * the one-shot commands print the same JSON on stderr.
 */
#ifndef PHONGD_PROBLEM_H
#define PHONGD_PROBLEM_H

#include <stddef.h>

struct problem {
    int status;          /* HTTP status; 0 = no problem recorded */
    const char *type;    /* a URI naming the kind, static storage */
    const char *title;   /* short, fixed per type, static storage */
    char detail[1024];   /* a sentence: what was expected, what was found */
    char pointer[4096];  /* RFC 6901 JSON Pointer of the offending member, "" = the whole body */
};

/* Records the first problem: status, type and title chosen from status, the
 * pointer copied, detail formatted printf-style. Does nothing if p already holds one. */
void problem_set(struct problem *p, int status, const char *pointer, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

/* Appends one reference token to a JSON Pointer held in buf (size bytes),
 * escaping '~' as "~0" and '/' as "~1". Returns 0, or -1 if it does not fit
 * (buf is then unchanged). */
int problem_pointer_push(char *buf, size_t size, const char *token);

/* The problem as an application/problem+json body: {"type","title","status",
 * "detail","pointer"}. Returns a malloc'd NUL-terminated string (caller frees)
 * and its length in *len, or NULL when out of memory. */
char *problem_to_json(const struct problem *p, size_t *len);

#endif
