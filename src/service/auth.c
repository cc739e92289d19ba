/* auth.c -- access tokens, compared in constant time (see auth.h). */
#include "service/auth.h"

#include <errno.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
#include <netinet/in.h>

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

/* The largest token file read: a few thousand tokens. */
#define AUTH_FILE_MAX ((size_t)1 << 20)

/* The whole of path, at most AUTH_FILE_MAX bytes, mem_alloc'd, its size in
 * *got; NULL with err. */
static char *read_whole(const char *path, size_t *got, char *err, size_t errlen)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(err, errlen, "--auth-token-file %s: %s", path, strerror(errno));
        return NULL;
    }
    char *buf = mem_alloc(AUTH_FILE_MAX + 1);
    *got = buf ? fread(buf, 1, AUTH_FILE_MAX + 1, f) : 0;
    int bad = !buf ? 1 : ferror(f) ? 2 : *got > AUTH_FILE_MAX ? 3 : 0;
    fclose(f);
    if (bad) {
        snprintf(err, errlen, "--auth-token-file %s: %s", path,
                 bad == 1 ? "out of memory" : bad == 2 ? "read error" : "larger than 1 MiB");
        mem_free(buf);
        return NULL;
    }
    return buf;
}

/* Line lineno of the file, s[0..len) without its '\n': 1 with the token
 * (trimmed of spaces, tabs and a '\r') at *tok, *tl bytes; 0 for a blank
 * line or a comment; -1 with err for a line that is not a token. */
static int line_token(const char *path, unsigned lineno, char *s, size_t len, char **tok, size_t *tl,
                      char *err, size_t errlen)
{
    if (memchr(s, '\0', len)) {
        snprintf(err, errlen, "--auth-token-file %s: line %u holds a NUL byte", path, lineno);
        return -1;
    }
    char *e = s + len;
    if (e > s && e[-1] == '\r') e--;
    if ((size_t)(e - s) > AUTH_TOKEN_MAX) {
        snprintf(err, errlen, "--auth-token-file %s: line %u is longer than %d bytes", path, lineno,
                 AUTH_TOKEN_MAX);
        return -1;
    }
    while (e > s && (e[-1] == ' ' || e[-1] == '\t')) e--;
    while (s < e && (*s == ' ' || *s == '\t')) s++;
    if (s == e || *s == '#') return 0;
    size_t n = (size_t)(e - s);
    bool visible = true;
    for (size_t i = 0; i < n && visible; i++)
        visible = (unsigned char)s[i] > 0x20 && (unsigned char)s[i] < 0x7f;
    if (!visible || n < AUTH_TOKEN_MIN) {
        snprintf(err, errlen,
                 "--auth-token-file %s: line %u is not a token (%d to %d visible ASCII "
                 "characters, no spaces)",
                 path, lineno, AUTH_TOKEN_MIN, AUTH_TOKEN_MAX);
        return -1;
    }
    *tok = s;
    *tl = n;
    return 1;
}

/* The tokens of path into *out (mem_alloc'd) and *n, or -1 with err. The
 * file is read whole, so that a NUL byte is seen as a byte (fgets would end
 * the line there and load what came before it as a token). */
static int read_tokens(const char *path, struct token **out, size_t *n, char *err, size_t errlen)
{
    size_t got = 0;
    char *buf = read_whole(path, &got, err, errlen);
    if (!buf) return -1;
    struct token *t = NULL;
    size_t cnt = 0, cap = 0;
    unsigned lineno = 0;
    int rc = 0;
    for (size_t pos = 0; pos < got && rc == 0;) {
        lineno++;
        char *s = buf + pos;
        char *nl = memchr(s, '\n', got - pos);
        size_t len = nl ? (size_t)(nl - s) : got - pos;
        pos += len + (nl ? 1 : 0);
        char *tok;
        size_t tl;
        int lt = line_token(path, lineno, s, len, &tok, &tl, err, errlen);
        if (lt < 0) rc = -1;
        if (lt <= 0) continue;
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
        memcpy(t[cnt].b, tok, tl);
        t[cnt].len = tl;
        cnt++;
    }
    memset(buf, 0, got);
    mem_free(buf);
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

/* --- repeated failures ---------------------------------------------------- */

/* Addresses remembered: a table this size, probed AUTH_PROBE slots deep; a
 * full neighbourhood gives its oldest entry to the new address, so a flood
 * of addresses costs the limit its memory of the oldest, never memory. */
#define AUTH_SLOTS 4096
#define AUTH_PROBE 8

struct slot {
    unsigned char addr[16]; /* IPv6, or IPv4 mapped */
    bool used;
    double window;          /* the start of its minute */
    unsigned fails;
};

struct auth_limiter {
    pthread_mutex_t lock;
    unsigned limit;
    struct slot s[AUTH_SLOTS];
};

struct auth_limiter *auth_limiter_create(unsigned per_minute)
{
    if (!per_minute) return NULL;
    struct auth_limiter *l = mem_calloc(1, sizeof *l);
    if (!l) return NULL;
    l->limit = per_minute;
    pthread_mutex_init(&l->lock, NULL);
    return l;
}

void auth_limiter_free(struct auth_limiter *l)
{
    if (!l) return;
    pthread_mutex_destroy(&l->lock);
    mem_free(l);
}

static void addr_key(const struct sockaddr *sa, unsigned char k[16])
{
    memset(k, 0, 16);
    if (!sa) return;
    if (sa->sa_family == AF_INET) {
        const struct sockaddr_in *in = (const struct sockaddr_in *)(const void *)sa;
        k[10] = k[11] = 0xff;
        memcpy(k + 12, &in->sin_addr, 4);
    } else if (sa->sa_family == AF_INET6) {
        const struct sockaddr_in6 *in6 = (const struct sockaddr_in6 *)(const void *)sa;
        memcpy(k, &in6->sin6_addr, 16);
    }
}

/* The slot of k, made (or taken from the oldest) when make is set; NULL if
 * absent. Under l->lock. */
static struct slot *find_slot(struct auth_limiter *l, const unsigned char k[16], bool make)
{
    uint32_t h = 2166136261u; /* FNV-1a */
    for (int i = 0; i < 16; i++) h = (h ^ k[i]) * 16777619u;
    struct slot *oldest = NULL;
    for (unsigned p = 0; p < AUTH_PROBE; p++) {
        struct slot *s = &l->s[(h + p) % AUTH_SLOTS];
        if (s->used && !memcmp(s->addr, k, 16)) return s;
        if (!oldest || !s->used || (oldest->used && s->window < oldest->window)) oldest = s;
    }
    if (!make) return NULL;
    memset(oldest, 0, sizeof *oldest);
    memcpy(oldest->addr, k, 16);
    oldest->used = true;
    return oldest;
}

bool auth_limited(struct auth_limiter *l, const struct sockaddr *sa, double now)
{
    if (!l) return false;
    unsigned char k[16];
    addr_key(sa, k);
    pthread_mutex_lock(&l->lock);
    struct slot *s = find_slot(l, k, false);
    bool over = s && now - s->window < AUTH_WINDOW_S && s->fails >= l->limit;
    pthread_mutex_unlock(&l->lock);
    return over;
}

double auth_failed(struct auth_limiter *l, const struct sockaddr *sa, double now)
{
    if (!l) return 0;
    unsigned char k[16];
    addr_key(sa, k);
    pthread_mutex_lock(&l->lock);
    struct slot *s = find_slot(l, k, true);
    if (now - s->window >= AUTH_WINDOW_S) {
        s->window = now;
        s->fails = 0;
    }
    s->fails++;
    double left = s->fails >= l->limit ? AUTH_WINDOW_S - (now - s->window) : 0;
    pthread_mutex_unlock(&l->lock);
    return left;
}

double auth_retry_after(struct auth_limiter *l, const struct sockaddr *sa, double now)
{
    if (!l) return 0;
    unsigned char k[16];
    addr_key(sa, k);
    pthread_mutex_lock(&l->lock);
    struct slot *s = find_slot(l, k, false);
    double left = s ? AUTH_WINDOW_S - (now - s->window) : 0;
    pthread_mutex_unlock(&l->lock);
    return left > 0 ? left : 0;
}
