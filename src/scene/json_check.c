/* json_check.c -- the strict raw-JSON pass before cJSON (see json_check.h).
 *
 * One recursive-descent reader over the bytes, recursion bounded by
 * JSON_MAX_DEPTH (checked before descending, so the input cannot overflow
 * the stack). Duplicate keys: the decoded keys of the objects still open live
 * on a stack (arena + entries), indexed by a chained hash table keyed by
 * (object number, key); closing an object pops its keys, so memory is bounded
 * by the open objects and a lookup is O(1) expected even for an object of a
 * million keys.
 *
 * With JSON_CHECK_FAST_POINTS, the root object's "points" value is first tried
 * by jc_fast_points, a flat loop for exactly [[n, n, n], ...] that converts
 * the numbers as it goes (json_number); on anything else it gives up without
 * a trace and the general reader takes the same bytes, errors included.
 * With JSON_CHECK_POINT_THREADS(n), a large array is read in up to n runs at
 * once, each used only once proven to start at a point (see jc_fast_points).
 */
#include "util/decimal_tables.h"
#include "scene/json_check.h"

#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "util/alloc.h"
#include "util/pool.h"

/* cJSON copies at most this many characters of a number (1.7.x). */
#define CJSON_NUMBER_MAX 63

/* the byte order eight_digits() reads words in */
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
#define LITTLE_ENDIAN_WORDS 0
#else
#define LITTLE_ENDIAN_WORDS 1
#endif

struct key_ent {
    uint64_t hash;
    size_t obj;      /* which object (numbered as they open) */
    size_t off, len; /* the decoded key in the arena (NUL after it) */
    size_t next;     /* next entry in the bucket chain, index + 1; 0 ends it */
};

struct seg {
    int is_key;
    size_t index;    /* array element */
    size_t off, len; /* key in the arena */
};

struct jc {
    const unsigned char *s;
    size_t len, pos;
    size_t nvalues, nobjects, depth;
    struct problem *err;
    char *arena;
    size_t alen, acap;
    struct key_ent *ents;
    size_t nents, ecap;
    size_t *buckets; /* heads, index + 1 */
    size_t nbuckets;
    struct seg path[JSON_MAX_DEPTH + 1];
    size_t npath;
    int key_nul_pending;
    struct json_note *notes;
    size_t nnotes, ncap;
    char *patched;
    int fast;                /* JSON_CHECK_FAST_POINTS asked for */
    unsigned point_threads;  /* JSON_CHECK_POINT_THREADS(n): n */
    struct pool *pool;       /* their threads */
    int fp_taken;            /* the root's "points" was read by jc_fast_points */
    size_t fp_start, fp_end; /* its bytes: [fp_start, fp_end) */
    size_t fp_ordinal, fp_count;
    double (*fp)[3];
};

static int jc_oom(struct jc *c)
{
    problem_set(c->err, 500, "", "out of memory while reading the body");
    return -1;
}

static void describe_byte(const struct jc *c, size_t at, char *buf, size_t size)
{
    if (at >= c->len) {
        snprintf(buf, size, "the end of the body");
        return;
    }
    unsigned char ch = c->s[at];
    if (ch >= 0x21 && ch < 0x7F && ch != '\'')
        snprintf(buf, size, "'%c'", ch);
    else
        snprintf(buf, size, "byte 0x%02X", ch);
}

/* A 400 with the position: "<what> at byte N (line L, column C)". */
static int jc_fail_at(struct jc *c, size_t at, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static int jc_fail_at(struct jc *c, size_t at, const char *fmt, ...)
{
    char what[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(what, sizeof what, fmt, ap);
    va_end(ap);
    size_t line = 1, col = 1;
    for (size_t i = 0; i < at && i < c->len; i++) {
        if (c->s[i] == '\n') {
            line++;
            col = 1;
        } else if ((c->s[i] & 0xC0) != 0x80) {
            col++;
        }
    }
    problem_set(c->err, 400, "", "%s at byte %zu (line %zu, column %zu)", what, at, line, col);
    return -1;
}

/* "expected X, found Y" at the current position. */
static int jc_expected(struct jc *c, const char *expected)
{
    char found[32];
    describe_byte(c, c->pos, found, sizeof found);
    return jc_fail_at(c, c->pos, "expected %s, found %s", expected, found);
}

static int jc_note(struct jc *c, size_t ordinal, int kind, double number)
{
    if (c->nnotes > 0 && c->notes[c->nnotes - 1].ordinal == ordinal) {
        c->notes[c->nnotes - 1].kinds |= kind;
        if (kind & JSON_NOTE_LONG_NUMBER) c->notes[c->nnotes - 1].number = number;
        return 0;
    }
    if (c->nnotes == c->ncap) {
        size_t cap = c->ncap ? c->ncap * 2 : 8;
        struct json_note *n = mem_realloc(c->notes, cap * sizeof *n);
        if (!n) return jc_oom(c);
        c->notes = n;
        c->ncap = cap;
    }
    c->notes[c->nnotes].ordinal = ordinal;
    c->notes[c->nnotes].kinds = kind;
    c->notes[c->nnotes].number = number;
    c->nnotes++;
    return 0;
}

/* Length of the valid UTF-8 sequence at s (n bytes left), 0 if invalid:
 * shortest form only, no surrogates, nothing above U+10FFFF. */
static size_t utf8_len(const unsigned char *s, size_t n)
{
    unsigned char c = s[0];
    if (c < 0x80) return 1;
    if (c >= 0xC2 && c <= 0xDF) return n >= 2 && (s[1] & 0xC0) == 0x80 ? 2 : 0;
    if (c >= 0xE0 && c <= 0xEF) {
        if (n < 3 || (s[1] & 0xC0) != 0x80 || (s[2] & 0xC0) != 0x80) return 0;
        if (c == 0xE0 && s[1] < 0xA0) return 0;  /* overlong */
        if (c == 0xED && s[1] >= 0xA0) return 0; /* UTF-16 surrogate */
        return 3;
    }
    if (c >= 0xF0 && c <= 0xF4) {
        if (n < 4 || (s[1] & 0xC0) != 0x80 || (s[2] & 0xC0) != 0x80 || (s[3] & 0xC0) != 0x80)
            return 0;
        if (c == 0xF0 && s[1] < 0x90) return 0;  /* overlong */
        if (c == 0xF4 && s[1] >= 0x90) return 0; /* above U+10FFFF */
        return 4;
    }
    return 0; /* continuation byte, C0/C1 (overlong), F5..FF */
}

static void jc_ws(struct jc *c)
{
    while (c->pos < c->len) {
        unsigned char ch = c->s[c->pos];
        if (ch != ' ' && ch != '\t' && ch != '\n' && ch != '\r') break;
        c->pos++;
    }
}

static int arena_put(struct jc *c, const void *p, size_t n)
{
    if (c->alen + n > c->acap) {
        size_t cap = c->acap ? c->acap : 256;
        while (cap < c->alen + n)
            cap *= 2;
        char *a = mem_realloc(c->arena, cap);
        if (!a) return jc_oom(c);
        c->arena = a;
        c->acap = cap;
    }
    memcpy(c->arena + c->alen, p, n);
    c->alen += n;
    return 0;
}

static int put_utf8(struct jc *c, uint32_t cp)
{
    unsigned char b[4];
    size_t n;
    if (cp < 0x80) {
        b[0] = (unsigned char)cp, n = 1;
    } else if (cp < 0x800) {
        b[0] = (unsigned char)(0xC0 | (cp >> 6));
        b[1] = (unsigned char)(0x80 | (cp & 0x3F));
        n = 2;
    } else if (cp < 0x10000) {
        b[0] = (unsigned char)(0xE0 | (cp >> 12));
        b[1] = (unsigned char)(0x80 | ((cp >> 6) & 0x3F));
        b[2] = (unsigned char)(0x80 | (cp & 0x3F));
        n = 3;
    } else {
        b[0] = (unsigned char)(0xF0 | (cp >> 18));
        b[1] = (unsigned char)(0x80 | ((cp >> 12) & 0x3F));
        b[2] = (unsigned char)(0x80 | ((cp >> 6) & 0x3F));
        b[3] = (unsigned char)(0x80 | (cp & 0x3F));
        n = 4;
    }
    return arena_put(c, b, n);
}

static int hex4(const struct jc *c, size_t at, uint32_t *out)
{
    if (at + 4 > c->len) return -1;
    uint32_t v = 0;
    for (size_t i = 0; i < 4; i++) {
        unsigned char h = c->s[at + i];
        v <<= 4;
        if (h >= '0' && h <= '9')
            v |= (uint32_t)(h - '0');
        else if (h >= 'a' && h <= 'f')
            v |= (uint32_t)(h - 'a' + 10);
        else if (h >= 'A' && h <= 'F')
            v |= (uint32_t)(h - 'A' + 10);
        else
            return -1;
    }
    *out = v;
    return 0;
}

/* A string at c->pos (the opening quote). With key set, its decoded bytes
 * are appended to the arena (then a NUL) and located by *off, *len. */
static int jc_string(struct jc *c, int key, size_t *off, size_t *len, int *has_nul)
{
    size_t start = c->pos;
    c->pos++; /* the quote */
    *has_nul = 0;
    if (key) *off = c->alen;
    for (;;) {
        if (c->pos >= c->len)
            return jc_fail_at(c, start, "unterminated string (no closing '\"') starting");
        unsigned char ch = c->s[c->pos];
        if (ch == '"') {
            c->pos++;
            break;
        }
        if (ch < 0x20)
            return jc_fail_at(c, c->pos,
                              "control character U+%04X inside a string (it must be escaped)", ch);
        if (ch != '\\') {
            /* A run of plain bytes, copied at once (UTF-8 was validated for
             * the whole body beforehand, so multi-byte characters are whole). */
            size_t run = c->pos + 1;
            while (run < c->len && c->s[run] != '"' && c->s[run] != '\\' && c->s[run] >= 0x20)
                run++;
            if (key && arena_put(c, c->s + c->pos, run - c->pos)) return -1;
            c->pos = run;
            continue;
        }
        size_t esc = c->pos;
        if (c->pos + 1 >= c->len)
            return jc_fail_at(c, start, "unterminated string (no closing '\"') starting");
        unsigned char e = c->s[c->pos + 1];
        const char *simple = strchr("\"\\/bfnrt", e);
        if (e != 0 && simple) {
            static const char map[] = "\"\\/\b\f\n\r\t";
            char d = map[simple - "\"\\/bfnrt"];
            if (key && arena_put(c, &d, 1)) return -1;
            c->pos += 2;
            continue;
        }
        if (e != 'u') {
            char found[32];
            describe_byte(c, c->pos + 1, found, sizeof found);
            return jc_fail_at(c, esc,
                              "invalid escape: expected one of \\\" \\\\ \\/ \\b \\f \\n \\r \\t "
                              "\\uXXXX, found backslash and %s",
                              found);
        }
        uint32_t cp;
        if (hex4(c, c->pos + 2, &cp))
            return jc_fail_at(c, esc, "invalid \\u escape: expected four hex digits");
        c->pos += 6;
        if (cp >= 0xDC00 && cp <= 0xDFFF)
            return jc_fail_at(c, esc,
                              "invalid \\u escape: a low surrogate \\u%04X without a "
                              "high surrogate before it (not a Unicode character)",
                              (unsigned)cp);
        if (cp >= 0xD800 && cp <= 0xDBFF) {
            uint32_t lo;
            if (c->pos + 1 >= c->len || c->s[c->pos] != '\\' || c->s[c->pos + 1] != 'u' ||
                hex4(c, c->pos + 2, &lo) || lo < 0xDC00 || lo > 0xDFFF)
                return jc_fail_at(c, esc,
                                  "invalid \\u escape: a high surrogate \\u%04X not "
                                  "followed by a low surrogate \\uDC00-\\uDFFF",
                                  (unsigned)cp);
            c->pos += 6;
            cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
        }
        if (cp == 0) *has_nul = 1;
        if (key && put_utf8(c, cp)) return -1;
    }
    if (key) {
        *len = c->alen - *off;
        char nul = '\0';
        if (arena_put(c, &nul, 1)) return -1;
    }
    return 0;
}

static uint64_t key_hash(size_t obj, const char *k, size_t n)
{
    uint64_t h = 1469598103934665603ull ^ ((uint64_t)obj * 0x9E3779B97F4A7C15ull);
    for (size_t i = 0; i < n; i++) {
        h ^= (unsigned char)k[i];
        h *= 1099511628211ull;
    }
    return h;
}

static int rehash(struct jc *c, size_t nb)
{
    size_t *b = mem_calloc(nb, sizeof *b);
    if (!b) return jc_oom(c);
    mem_free(c->buckets);
    c->buckets = b;
    c->nbuckets = nb;
    for (size_t i = 0; i < c->nents; i++) {
        size_t h = (size_t)(c->ents[i].hash & (nb - 1));
        c->ents[i].next = b[h];
        b[h] = i + 1;
    }
    return 0;
}

/* Builds the pointer of the current path plus key token (truncated at a
 * whole token if it does not fit; *cut says so). */
static void path_pointer(const struct jc *c, const char *last, char *buf, size_t size, int *cut)
{
    buf[0] = '\0';
    *cut = 0;
    for (size_t i = 0; i < c->npath && !*cut; i++) {
        char idx[24];
        const char *tok = c->path[i].is_key ? c->arena + c->path[i].off : idx;
        if (!c->path[i].is_key) snprintf(idx, sizeof idx, "%zu", c->path[i].index);
        if (problem_pointer_push(buf, size, tok)) *cut = 1;
    }
    if (!*cut && last && problem_pointer_push(buf, size, last)) *cut = 1;
}

/* Registers key (arena off, len) of object obj; a 400 if it is already there. */
static int jc_key(struct jc *c, size_t obj, size_t off, size_t len, size_t at)
{
    const char *k = c->arena + off;
    uint64_t h = key_hash(obj, k, len);
    if (c->nbuckets) {
        for (size_t e = c->buckets[h & (c->nbuckets - 1)]; e; e = c->ents[e - 1].next) {
            const struct key_ent *x = &c->ents[e - 1];
            if (x->hash == h && x->obj == obj && x->len == len &&
                memcmp(c->arena + x->off, k, len) == 0) {
                char ptr[sizeof c->err->pointer];
                int cut;
                path_pointer(c, k, ptr, sizeof ptr, &cut);
                char shown[80];
                size_t n = len < 60 ? len : 60;
                memcpy(shown, k, n);
                shown[n] = '\0';
                problem_set(c->err, 400, ptr,
                            "duplicate key \"%s%s\" at byte %zu: the object already has a member "
                            "of that name, and JSON does not say which one counts%s",
                            shown, len > 60 ? "..." : "", at,
                            cut ? " (pointer shortened: too long)" : "");
                return -1;
            }
        }
    }
    if (c->nents == c->ecap) {
        size_t cap = c->ecap ? c->ecap * 2 : 64;
        struct key_ent *n = mem_realloc(c->ents, cap * sizeof *n);
        if (!n) return jc_oom(c);
        c->ents = n;
        c->ecap = cap;
    }
    struct key_ent *x = &c->ents[c->nents++];
    x->hash = h;
    x->obj = obj;
    x->off = off;
    x->len = len;
    x->next = 0;
    if (c->nents > c->nbuckets) return rehash(c, c->nbuckets ? c->nbuckets * 4 : 64);
    size_t b = (size_t)(h & (c->nbuckets - 1));
    x->next = c->buckets[b];
    c->buckets[b] = c->nents;
    return 0;
}

/* Pops the keys of a closing object: the newest entries head their chains. */
static void jc_pop_keys(struct jc *c, size_t ent_mark, size_t arena_mark)
{
    while (c->nents > ent_mark) {
        struct key_ent *x = &c->ents[c->nents - 1];
        c->buckets[x->hash & (c->nbuckets - 1)] = x->next;
        c->nents--;
    }
    c->alen = arena_mark;
}

/* ---- the fast reader of the root's "points" ------------------------------ */

/* m / 10^k correctly rounded (m < 2^64, 1 <= k <= 22), or -1 when it cannot
 * be decided here. A candidate c = M 2^E (from one division, within a few
 * ulps) is checked exactly: with t = E + k < 0, m / 10^k - c has the sign of
 * m 2^-t - M 5^k, and half an ulp of c is 5^k / 2 on that scale, so c is the
 * rounding iff |m 2^(1-t) - 2 M 5^k| < 5^k (= 5^k: ties to even M). Else it
 * steps one ulp towards the value. M = 2^52 (a narrower gap below) and
 * anything outside the 128-bit range fall back to strtod. */
static double near_quotient(uint64_t m, int k)
{
    double c = (double)m / pow10_exact[k];
    for (int step = 0; step < 4; step++) {
        uint64_t bits;
        memcpy(&bits, &c, sizeof bits);
        int be = (int)(bits >> 52) & 0x7ff;
        if (be == 0 || be == 0x7ff) return -1;
        uint64_t M = (bits & ((1ull << 52) - 1)) | (1ull << 52);
        if (M == (1ull << 52)) return -1;
        int t = be - 1075 + k;
        if (t >= 0 || -t > 62) return -1;
        u128 lhs = (u128)m << (1 - t);
        u128 rhs = (u128)M * pow5_u64[k] * 2;
        u128 h = pow5_u64[k];
        u128 d = lhs >= rhs ? lhs - rhs : rhs - lhs;
        if (d < h || (d == h && !(M & 1))) return c;
        bits = lhs > rhs ? bits + 1 : bits - 1;
        memcpy(&c, &bits, sizeof c);
    }
    return -1;
}

/* When the 8 bytes at s are all ASCII digits: 1, and their value in *v (the
 * first the most significant; SWAR, as simdjson's parse_eight_digits).
 * The check: every byte is 0x3X, and adding 6 leaves it 0x3X (X <= 9). */
static int eight_digits(const unsigned char *s, uint32_t *v)
{
    uint64_t w;
    memcpy(&w, s, 8);
    if (((w & 0xF0F0F0F0F0F0F0F0ull) |
         (((w + 0x0606060606060606ull) & 0xF0F0F0F0F0F0F0F0ull) >> 4)) != 0x3333333333333333ull)
        return 0;
    if (!LITTLE_ENDIAN_WORDS) w = __builtin_bswap64(w);
    w = (w & 0x0F0F0F0F0F0F0F0Full) * 2561 >> 8;
    w = (w & 0x00FF00FF00FF00FFull) * 6553601 >> 16;
    *v = (uint32_t)((w & 0x0000FFFF0000FFFFull) * 42949672960001ull >> 32);
    return 1;
}

/* The decimal digits from s[*i] on folded into *m (m * 10 + d each, which
 * wraps past 19 digits), *i moved past them. */
static inline void fold_digits(const unsigned char *s, size_t n, size_t *i, uint64_t *m)
{
    size_t k = *i;
    uint64_t acc = *m;
    uint32_t v8;
    unsigned d;
    while (k + 8 <= n && eight_digits(s + k, &v8)) {
        acc = acc * 100000000u + v8; /* the same wrap-around as 8 steps of the loop below */
        k += 8;
    }
    while (k < n && (d = (unsigned)s[k] - '0') <= 9) {
        acc = acc * 10 + d;
        k++;
    }
    *i = k;
    *m = acc;
}

/* The exponent part at s[*i] ("e" or "E", a sign, digits), if any, added
 * to *e10 (its magnitude capped at 100000), *i moved past it. 0, or -1
 * for an "e" without a digit. */
static inline int add_exponent(const unsigned char *s, size_t n, size_t *i, long *e10)
{
    size_t k = *i;
    if (!(k < n && (s[k] == 'e' || s[k] == 'E'))) return 0;
    k++;
    int eneg = 0;
    if (k < n && (s[k] == '+' || s[k] == '-')) eneg = s[k++] == '-';
    size_t es = k;
    long ex = 0;
    unsigned d;
    while (k < n && (d = (unsigned)s[k] - '0') <= 9) {
        if (ex < 100000) ex = ex * 10 + (long)d;
        k++;
    }
    if (k == es) return -1;
    *e10 += eneg ? -ex : ex;
    *i = k;
    return 0;
}

size_t json_number(const char *text, size_t n, double *out)
{
    const unsigned char *s = (const unsigned char *)text;
    size_t i = 0;
    int neg = 0;
    uint64_t m = 0; /* the digits (wraps when there are more than 19: then unused) */
    long e10 = 0;
    if (i < n && s[i] == '-') {
        neg = 1;
        i++;
    }
    size_t is = i;
    fold_digits(s, n, &i, &m);
    size_t intd = i - is;
    if (intd == 0) return 0;
    if (s[is] == '0' && intd > 1) return 0; /* leading zero */
    size_t fs = i, fd = 0;
    if (i < n && s[i] == '.') {
        fs = ++i;
        fold_digits(s, n, &i, &m);
        fd = i - fs;
        if (fd == 0) return 0;
        e10 = -(long)fd;
    }
    if (add_exponent(s, n, &i, &e10) != 0) return 0;
    if (i > CJSON_NUMBER_MAX) return 0;
    int exact = 0;
    if (intd + fd <= 19) {
        exact = 1; /* m holds every digit */
    } else if (s[is] == '0') {
        /* 0.000ddd: the zeros after the point are not significant */
        size_t z = fs;
        while (z < fs + fd && s[z] == '0')
            z++;
        exact = fs + fd - z <= 19;
    }
    double v;
    if (exact && m == 0) {
        v = 0; /* 0, 0.000, 0e999: zero whatever the exponent */
    } else if (exact && m <= (1ull << 53) && e10 >= -22 && e10 <= 22) {
        /* Clinger: m and 10^|e10| are exact doubles, one operation rounds. */
        v = e10 < 0 ? (double)m / pow10_exact[-e10] : (double)m * pow10_exact[e10];
    } else if (exact && e10 < 0 && e10 >= -22 && (v = near_quotient(m, (int)-e10)) > 0) {
        /* up to 19 digits, decided exactly in integers */
    } else {
        char buf[CJSON_NUMBER_MAX + 1];
        memcpy(buf, text, i);
        buf[i] = '\0';
        *out = strtod(buf, NULL); /* the sign included */
        return i;
    }
    *out = neg ? -v : v;
    return i;
}

static size_t skip_ws(const unsigned char *s, size_t n, size_t p)
{
    while (p < n && (s[p] == ' ' || s[p] == '\n' || s[p] == '\r' || s[p] == '\t'))
        p++;
    return p;
}

/* A run of the root's "points": the points from the one whose '[' is the
 * first non-space byte at or after start, up to the point whose '[' is at
 * stop (handed over to the next run) or the array's closing ']'. */
struct point_run {
    const unsigned char *s;
    size_t n;
    size_t start, stop; /* stop: SIZE_MAX when the run goes to the end */
    double (*pts)[3];
    size_t count, cap;
    size_t end; /* RUN_HANDOFF: stop; RUN_END: just past the ']' */
    enum { RUN_FAILED, RUN_HANDOFF, RUN_END } status;
};

/* Reads the run (status says how it ended; RUN_FAILED on anything that is
 * not [number, number, number] and on no memory). A run that passes its
 * stop without a point starting there goes on to the end: that stop was
 * not a point's start, so the next run is not to be used. */
static void read_point_run(struct point_run *r)
{
    const unsigned char *s = r->s;
    size_t n = r->n, p = r->start;
    r->status = RUN_FAILED;
    for (;;) {
        p = skip_ws(s, n, p);
        if (p >= n || s[p] != '[') return;
        if (p >= r->stop) {
            if (p == r->stop) {
                r->status = RUN_HANDOFF;
                r->end = p;
                return;
            }
            r->stop = SIZE_MAX;
        }
        p++;
        if (r->count == r->cap) {
            /* Doubling. (One allocation sized from the bytes left is slower:
             * above glibc's mmap threshold every request faults in fresh
             * pages, where the doubled blocks are reused from the heap.) */
            size_t nc = r->cap ? r->cap * 2 : 1024;
            double(*np)[3] = mem_realloc(r->pts, nc * sizeof *np);
            if (!np) return;
            r->pts = np;
            r->cap = nc;
        }
        for (int k = 0; k < 3; k++) {
            p = skip_ws(s, n, p);
            size_t l = json_number((const char *)s + p, n - p, &r->pts[r->count][k]);
            if (l == 0) return;
            p = skip_ws(s, n, p + l);
            if (p >= n || s[p] != (k < 2 ? ',' : ']')) return;
            p++;
        }
        r->count++;
        p = skip_ws(s, n, p);
        if (p < n && s[p] == ',') {
            p++;
            continue;
        }
        if (p < n && s[p] == ']') {
            r->status = RUN_END;
            r->end = p + 1;
            return;
        }
        return;
    }
}

/* A task of the pool: run i. */
static void point_run_task(void *arg, unsigned i)
{
    read_point_run((struct point_run *)arg + i);
}

/* Below this many bytes after the array's '[', one thread reads the points. */
#define POINT_RUN_MIN_BYTES ((size_t)1 << 20)
#define POINT_RUNS_MAX 8

/* Appends run b's points to run a's; 0 when out of memory. */
static int join_runs(struct point_run *a, struct point_run *b)
{
    if (!b->count) return 1;
    if (a->cap - a->count < b->count) {
        size_t nc = a->count + b->count;
        double(*np)[3] = mem_realloc(a->pts, nc * sizeof *np);
        if (!np) return 0;
        a->pts = np;
        a->cap = nc;
    }
    memcpy(a->pts + a->count, b->pts, b->count * sizeof *b->pts);
    a->count += b->count;
    return 1;
}

/* The root's "points" at c->pos ('['): when it is exactly an array of one or
 * more [number, number, number] (JSON whitespace anywhere, numbers of at most
 * CJSON_NUMBER_MAX characters), reads it into c->fp, moves c->pos past it and
 * returns 1. Anything else (or no memory) returns 0 with nothing changed, and
 * the general reader takes it from there, errors and all.
 *
 * With c->point_threads > 1 and a large body, the bytes are cut into runs
 * that start at the first '[' after equally spaced offsets, one thread
 * each, speculatively: run t is used only when run t-1 ended with a point
 * starting exactly where run t starts, which proves it a point of this
 * array (inside it every '[' opens a point), so the points read are the
 * very ones one thread reading from the start would read. Otherwise
 * (the array ended earlier, a run failed) this thread reads on from the
 * last good point; the other runs' work is thrown away. */
static int jc_fast_points(struct jc *c)
{
    const unsigned char *s = c->s;
    size_t n = c->len, first = c->pos + 1;
    struct point_run runs[POINT_RUNS_MAX];
    unsigned nruns = 1;
    runs[0] = (struct point_run){s, n, first, SIZE_MAX, NULL, 0, 0, 0, RUN_FAILED};
    unsigned want = c->point_threads > POINT_RUNS_MAX ? POINT_RUNS_MAX : c->point_threads;
    if (want > 1 && n - first >= POINT_RUN_MIN_BYTES) {
        for (unsigned t = 1; t < want; t++) {
            size_t from = first + (n - first) / want * t;
            const unsigned char *b = memchr(s + from, '[', n - from);
            size_t at = b ? (size_t)(b - s) : n;
            if (at >= n || at <= runs[nruns - 1].start) break;
            runs[nruns - 1].stop = at;
            runs[nruns] = (struct point_run){s, n, at, SIZE_MAX, NULL, 0, 0, 0, RUN_FAILED};
            nruns++;
        }
    }
    /* the runs on the pool's workers and this thread at once (without a
     * pool, all here in turn: the same outcome) */
    pool_for(c->pool, nruns, nruns, point_run_task, runs);
    struct point_run *r0 = &runs[0];
    unsigned next = 1;
    while (r0->status == RUN_HANDOFF) {
        struct point_run *r = &runs[next];
        if (r->status != RUN_FAILED && join_runs(r0, r)) {
            r0->status = r->status;
            r0->end = r->end;
            next++;
        } else {
            /* read on from run next's first point, alone */
            struct point_run rest = {s, n, r->start, SIZE_MAX, r0->pts, r0->count, r0->cap, 0,
                                     RUN_FAILED};
            read_point_run(&rest);
            r0->pts = rest.pts;
            r0->count = rest.count;
            r0->cap = rest.cap;
            r0->status = rest.status;
            r0->end = rest.end;
            next = nruns;
        }
    }
    for (unsigned t = 1; t < nruns; t++)
        mem_free(runs[t].pts);
    if (r0->status != RUN_END) {
        mem_free(r0->pts);
        return 0;
    }
    c->fp_taken = 1;
    c->fp_start = c->pos;
    c->fp_end = r0->end;
    c->fp_ordinal = c->nvalues;
    c->fp_count = r0->count;
    c->fp = r0->pts;
    c->nvalues += 1 + 4 * r0->count; /* the array, and each point and its 3 numbers */
    c->pos = r0->end;
    return 1;
}

static int jc_value(struct jc *c);

static int jc_object(struct jc *c)
{
    if (c->depth >= JSON_MAX_DEPTH)
        return jc_fail_at(c, c->pos, "nesting deeper than %d levels of objects and arrays",
                          JSON_MAX_DEPTH);
    c->depth++;
    size_t obj = c->nobjects++;
    size_t ent_mark = c->nents, arena_mark = c->alen;
    c->pos++; /* '{' */
    jc_ws(c);
    if (c->pos < c->len && c->s[c->pos] == '}') {
        c->pos++;
    } else {
        for (;;) {
            jc_ws(c);
            if (c->pos >= c->len || c->s[c->pos] != '"')
                return jc_expected(c, "a key (a string in double quotes)");
            size_t at = c->pos, off = 0, len = 0;
            int nul;
            if (jc_string(c, 1, &off, &len, &nul)) return -1;
            if (jc_key(c, obj, off, len, at)) return -1;
            jc_ws(c);
            if (c->pos >= c->len || c->s[c->pos] != ':') return jc_expected(c, "':' after the key");
            c->pos++;
            struct seg *sg = &c->path[c->npath++];
            sg->is_key = 1;
            sg->off = off;
            sg->len = len;
            c->key_nul_pending = nul;
            if (c->fast && !c->fp_taken && c->depth == 1 && len == 6 &&
                memcmp(c->arena + off, "points", 6) == 0) {
                jc_ws(c);
                if (!(c->pos < c->len && c->s[c->pos] == '[' && jc_fast_points(c)) && jc_value(c))
                    return -1;
            } else if (jc_value(c)) {
                return -1;
            }
            c->npath--;
            jc_ws(c);
            if (c->pos < c->len && c->s[c->pos] == ',') {
                c->pos++;
                continue;
            }
            if (c->pos < c->len && c->s[c->pos] == '}') {
                c->pos++;
                break;
            }
            return jc_expected(c, "',' or '}' after an object member");
        }
    }
    jc_pop_keys(c, ent_mark, arena_mark);
    c->depth--;
    return 0;
}

static int jc_array(struct jc *c)
{
    if (c->depth >= JSON_MAX_DEPTH)
        return jc_fail_at(c, c->pos, "nesting deeper than %d levels of objects and arrays",
                          JSON_MAX_DEPTH);
    c->depth++;
    c->pos++; /* '[' */
    jc_ws(c);
    if (c->pos < c->len && c->s[c->pos] == ']') {
        c->pos++;
    } else {
        struct seg *sg = &c->path[c->npath++];
        sg->is_key = 0;
        sg->index = 0;
        for (;;) {
            if (jc_value(c)) return -1;
            jc_ws(c);
            if (c->pos < c->len && c->s[c->pos] == ',') {
                c->pos++;
                sg->index++;
                continue;
            }
            if (c->pos < c->len && c->s[c->pos] == ']') {
                c->pos++;
                break;
            }
            return jc_expected(c, "',' or ']' after an array element");
        }
        c->npath--;
    }
    c->depth--;
    return 0;
}

static int is_digit(const struct jc *c, size_t at)
{
    return at < c->len && c->s[at] >= '0' && c->s[at] <= '9';
}

static int jc_number(struct jc *c, size_t ordinal)
{
    size_t start = c->pos;
    if (c->s[c->pos] == '-') c->pos++;
    if (!is_digit(c, c->pos)) return jc_expected(c, "a digit after '-'");
    if (c->s[c->pos] == '0') {
        c->pos++;
        if (is_digit(c, c->pos))
            return jc_fail_at(c, start, "a number with a leading zero (JSON does not allow it)");
    } else {
        while (is_digit(c, c->pos))
            c->pos++;
    }
    if (c->pos < c->len && c->s[c->pos] == '.') {
        c->pos++;
        if (!is_digit(c, c->pos)) return jc_expected(c, "a digit after the decimal point");
        while (is_digit(c, c->pos))
            c->pos++;
    }
    if (c->pos < c->len && (c->s[c->pos] == 'e' || c->s[c->pos] == 'E')) {
        c->pos++;
        if (c->pos < c->len && (c->s[c->pos] == '+' || c->s[c->pos] == '-')) c->pos++;
        if (!is_digit(c, c->pos)) return jc_expected(c, "a digit in the exponent");
        while (is_digit(c, c->pos))
            c->pos++;
    }
    size_t n = c->pos - start;
    if (n <= CJSON_NUMBER_MAX) return 0;
    /* Too long for cJSON: read it here, hand cJSON a "0" in its place. */
    char *text = mem_alloc(n + 1);
    if (!text) return jc_oom(c);
    memcpy(text, c->s + start, n);
    text[n] = '\0';
    double v = strtod(text, NULL);
    mem_free(text);
    if (!c->patched) {
        c->patched = mem_alloc(c->len);
        if (!c->patched) return jc_oom(c);
        memcpy(c->patched, c->s, c->len);
    }
    c->patched[start] = '0';
    memset(c->patched + start + 1, ' ', n - 1);
    return jc_note(c, ordinal, JSON_NOTE_LONG_NUMBER, v);
}

static int jc_literal(struct jc *c, const char *word)
{
    size_t n = strlen(word);
    if (c->len - c->pos < n || memcmp(c->s + c->pos, word, n) != 0)
        return jc_expected(c, "a value (object, array, string, number, true, false or null)");
    c->pos += n;
    return 0;
}

static int jc_value(struct jc *c)
{
    jc_ws(c);
    if (c->pos >= c->len) return jc_expected(c, "a value");
    size_t ordinal = c->nvalues++;
    if (c->key_nul_pending) {
        c->key_nul_pending = 0;
        if (jc_note(c, ordinal, JSON_NOTE_KEY_NUL, 0)) return -1;
    }
    unsigned char ch = c->s[c->pos];
    switch (ch) {
    case '{':
        return jc_object(c);
    case '[':
        return jc_array(c);
    case '"': {
        int nul;
        if (jc_string(c, 0, NULL, NULL, &nul)) return -1;
        return nul ? jc_note(c, ordinal, JSON_NOTE_VALUE_NUL, 0) : 0;
    }
    case 't':
        return jc_literal(c, "true");
    case 'f':
        return jc_literal(c, "false");
    case 'n':
        return jc_literal(c, "null");
    default:
        if (ch == '-' || (ch >= '0' && ch <= '9')) return jc_number(c, ordinal);
        return jc_expected(c, "a value (object, array, string, number, true, false or null)");
    }
}

static void jc_release(struct jc *c)
{
    mem_free(c->arena);
    mem_free(c->ents);
    mem_free(c->buckets);
}

int json_check(const char *body, size_t len, struct json_check *out, struct problem *err)
{
    return json_check_opts(body, len, 0, NULL, out, err);
}

/* The body is UTF-8 without a byte-order mark: 0, or -1 with the 400. */
static int check_utf8(struct jc *c)
{
    size_t len = c->len;
    if (len >= 3 && c->s[0] == 0xEF && c->s[1] == 0xBB && c->s[2] == 0xBF) {
        problem_set(c->err, 400, "",
                    "the body starts with a byte-order mark (U+FEFF): expected UTF-8 JSON "
                    "without one");
        return -1;
    }
    for (size_t i = 0; i < len;) {
        if (c->s[i] < 0x80) { /* ASCII: eight bytes at a time */
            uint64_t w;
            while (i + 8 <= len && (memcpy(&w, c->s + i, 8), (w & 0x8080808080808080ull) == 0))
                i += 8;
            while (i < len && c->s[i] < 0x80)
                i++;
            continue;
        }
        size_t n = utf8_len(c->s + i, len - i);
        if (n == 0) {
            problem_set(c->err, 400, "",
                        "the body is not valid UTF-8: byte 0x%02X at byte %zu does not start a "
                        "valid UTF-8 sequence (overlong, surrogate, truncated or out of range)",
                        c->s[i], i);
            return -1;
        }
        i += n;
    }
    return 0;
}

/* The fast reader took the points: cJSON gets the text with the points
 * array replaced by "[]", and out the points. 0, or -1 out of memory (the
 * 500 set). */
static int patch_points(struct jc *c, const char *body, struct json_check *out)
{
    const char *src = c->patched ? c->patched : body;
    size_t tail = c->len - c->fp_end, nl = c->fp_start + 2 + tail;
    char *t = mem_alloc(nl);
    if (!t) {
        jc_oom(c);
        return -1;
    }
    memcpy(t, src, c->fp_start);
    t[c->fp_start] = '[';
    t[c->fp_start + 1] = ']';
    memcpy(t + c->fp_start + 2, src + c->fp_end, tail);
    mem_free(c->patched);
    c->patched = t;
    out->patched_len = nl;
    out->points = c->fp;
    out->npoints = c->fp_count;
    out->points_ordinal = c->fp_ordinal;
    c->fp = NULL;
    return 0;
}

int json_check_opts(const char *body, size_t len, unsigned flags, struct pool *pool,
                    struct json_check *out, struct problem *err)
{
    memset(out, 0, sizeof *out);
    struct jc *c = mem_calloc(1, sizeof *c);
    if (!c) {
        problem_set(err, 500, "", "out of memory while reading the body");
        return -1;
    }
    c->s = (const unsigned char *)body;
    c->len = len;
    c->err = err;
    c->fast = (flags & JSON_CHECK_FAST_POINTS) != 0;
    c->point_threads = (flags >> JSON_CHECK_POINT_THREADS_SHIFT) & 0xffu;
    c->pool = pool;
    int rc = -1;
    if (check_utf8(c)) goto done;
    jc_ws(c);
    if (c->pos >= len) {
        problem_set(err, 400, "", "the body is empty: expected a JSON object (a scene)");
        goto done;
    }
    if (jc_value(c)) goto done;
    jc_ws(c);
    if (c->pos < len) {
        char found[32];
        describe_byte(c, c->pos, found, sizeof found);
        jc_fail_at(c, c->pos, "unexpected %s after the JSON value (expected the end of the body)",
                   found);
        goto done;
    }
    if (c->fp_taken) {
        if (patch_points(c, body, out)) goto done;
    } else {
        out->patched_len = len;
    }
    out->notes = c->notes;
    out->nnotes = c->nnotes;
    out->nvalues = c->nvalues;
    out->patched = c->patched;
    c->notes = NULL;
    c->patched = NULL;
    rc = 0;
done:
    mem_free(c->notes);
    mem_free(c->patched);
    mem_free(c->fp);
    jc_release(c);
    mem_free(c);
    return rc;
}

void json_check_free(struct json_check *jc)
{
    if (!jc) return;
    mem_free(jc->notes);
    mem_free(jc->patched);
    mem_free(jc->points);
    memset(jc, 0, sizeof *jc);
}
