/* auth.c -- access tokens, compared in constant time (see auth.h). */
#include "service/auth.h"

#include <errno.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>

#include "util/alloc.h"

struct token {
    unsigned char b[AUTH_TOKEN_MAX]; /* zero-padded */
    size_t len;
};

struct auth {
    pthread_rwlock_t lock;
    char *path;
    struct token *tok; /* under lock */
    size_t n;
};

/* The tokens of path into *out (mem_alloc'd) and *n, or -1 with err. */
static int read_tokens(const char *path, struct token **out, size_t *n, char *err, size_t errlen)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        snprintf(err, errlen, "--auth-token-file %s: %s", path, strerror(errno));
        return -1;
    }
    struct token *t = NULL;
    size_t cnt = 0, cap = 0;
    char line[AUTH_TOKEN_MAX + 64];
    unsigned lineno = 0;
    int rc = 0;
    while (fgets(line, sizeof line, f)) {
        lineno++;
        size_t len = strlen(line);
        if (len == sizeof line - 1 && line[len - 1] != '\n') {
            snprintf(err, errlen, "--auth-token-file %s: line %u is longer than %d bytes", path,
                     lineno, AUTH_TOKEN_MAX);
            rc = -1;
            break;
        }
        char *s = line, *e = line + len;
        while (e > s && (e[-1] == '\n' || e[-1] == '\r' || e[-1] == ' ' || e[-1] == '\t')) e--;
        while (s < e && (*s == ' ' || *s == '\t')) s++;
        if (s == e || *s == '#') continue;
        size_t tl = (size_t)(e - s);
        bool visible = tl <= AUTH_TOKEN_MAX;
        for (size_t i = 0; i < tl && visible; i++)
            visible = (unsigned char)s[i] > 0x20 && (unsigned char)s[i] < 0x7f;
        if (!visible) {
            snprintf(err, errlen,
                     "--auth-token-file %s: line %u is not a token (1 to %d visible ASCII "
                     "characters, no spaces)",
                     path, lineno, AUTH_TOKEN_MAX);
            rc = -1;
            break;
        }
        if (cnt == cap) {
            size_t nc = cap ? 2 * cap : 8;
            struct token *g = mem_realloc(t, nc * sizeof *g);
            if (!g) {
                snprintf(err, errlen, "--auth-token-file %s: out of memory", path);
                rc = -1;
                break;
            }
            t = g;
            cap = nc;
        }
        memset(&t[cnt], 0, sizeof t[cnt]);
        memcpy(t[cnt].b, s, tl);
        t[cnt].len = tl;
        cnt++;
    }
    if (rc == 0 && ferror(f)) {
        snprintf(err, errlen, "--auth-token-file %s: read error", path);
        rc = -1;
    }
    fclose(f);
    memset(line, 0, sizeof line);
    if (rc) {
        if (t) memset(t, 0, cnt * sizeof *t);
        mem_free(t);
        return -1;
    }
    *out = t;
    *n = cnt;
    return 0;
}

struct auth *auth_load(const char *path, char *err, size_t errlen)
{
    struct auth *a = mem_calloc(1, sizeof *a);
    size_t pl = strlen(path);
    char *p = a ? mem_alloc(pl + 1) : NULL;
    if (!p) {
        mem_free(a);
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    memcpy(p, path, pl + 1);
    a->path = p;
    if (read_tokens(path, &a->tok, &a->n, err, errlen) != 0) {
        mem_free(p);
        mem_free(a);
        return NULL;
    }
    pthread_rwlock_init(&a->lock, NULL);
    return a;
}

int auth_reload(struct auth *a, char *err, size_t errlen)
{
    struct token *t = NULL;
    size_t n = 0;
    if (read_tokens(a->path, &t, &n, err, errlen) != 0) return -1;
    pthread_rwlock_wrlock(&a->lock);
    struct token *old = a->tok;
    size_t oldn = a->n;
    a->tok = t;
    a->n = n;
    pthread_rwlock_unlock(&a->lock);
    if (old) memset(old, 0, oldn * sizeof *old);
    mem_free(old);
    return (int)n;
}

bool auth_check(struct auth *a, const char *h)
{
    if (!a || !h) return false;
    while (*h == ' ' || *h == '\t') h++;
    if (strncasecmp(h, "Bearer", 6) != 0 || (h[6] != ' ' && h[6] != '\t')) return false;
    h += 6;
    while (*h == ' ' || *h == '\t') h++;
    size_t len = strlen(h);
    while (len && (h[len - 1] == ' ' || h[len - 1] == '\t')) len--;
    if (len == 0 || len > AUTH_TOKEN_MAX) return false;
    unsigned char given[AUTH_TOKEN_MAX] = {0};
    memcpy(given, h, len);
    pthread_rwlock_rdlock(&a->lock);
    unsigned found = 0;
    for (size_t k = 0; k < a->n; k++) {
        /* every byte of every token, and the lengths, folded into diff */
        const volatile unsigned char *b = a->tok[k].b;
        unsigned diff = (unsigned)(a->tok[k].len ^ len);
        for (size_t i = 0; i < AUTH_TOKEN_MAX; i++) diff |= (unsigned)(b[i] ^ given[i]);
        /* 1 when diff == 0, without a branch */
        found |= 1u & ((diff - 1u) >> (sizeof diff * 8 - 1));
    }
    pthread_rwlock_unlock(&a->lock);
    memset(given, 0, sizeof given);
    return found != 0;
}

void auth_free(struct auth *a)
{
    if (!a) return;
    if (a->tok) memset(a->tok, 0, a->n * sizeof *a->tok);
    mem_free(a->tok);
    mem_free(a->path);
    pthread_rwlock_destroy(&a->lock);
    mem_free(a);
}
