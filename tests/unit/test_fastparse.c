/* test_fastparse.c -- the fast "points" reader of src/scene/json_check.c and
 * src/scene/scene.c against the general path it short-cuts.
 *
 *   - json_number() against strtod, bit for bit, on edge cases and millions
 *     of random decimal strings (short ones around Clinger's limits: 2^53,
 *     10^22; long ones; zeros; overflow and underflow), and its length and
 *     refusals against the JSON number grammar;
 *   - scene_parse() (fast reader on /v1/intensities) against
 *     scene_parse_general() (no fast reader) on random valid and invalid
 *     documents: the same outcome, the same problem (status, pointer,
 *     detail) or the same scene bit for bit; and json_check with and without
 *     JSON_CHECK_FAST_POINTS: the same verdict and value count;
 *   - a large document both ways, valid and with one bad last point.
 */
#define _GNU_SOURCE /* RTLD_NEXT */
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../testhelp.h"
#include "util/alloc.h"
#include "util/pool.h"
#include "scene/json_check.h"
#include "scene/scene_test.h"
#include "scene.h"

/* The point threads' pool: its workers' task count shows that a split
 * really reached them (an ignored thread option shows as 0). */
static struct pool *tpool;

static uint64_t rng_state = 0x9E3779B97F4A7C15ull;

static uint64_t rnd(void)
{
    uint64_t x = rng_state;
    x ^= x << 13;
    x ^= x >> 7;
    x ^= x << 17;
    return rng_state = x;
}

static unsigned rn(unsigned n) { return (unsigned)(rnd() % n); }

/* ---- json_number ---------------------------------------------------------- */

static unsigned long num_bad; /* mismatches, for one summary check */

/* Compares json_number on s (a NUL-terminated candidate) with strtod and
 * with the expected length want_len (0: must be refused). */
static void num_case(const char *s, size_t want_len)
{
    double got = 12345.678;
    size_t l = json_number(s, strlen(s), &got);
    int ok = l == want_len;
    if (ok && l > 0) {
        char buf[128];
        memcpy(buf, s, l);
        buf[l] = '\0';
        double ref = strtod(buf, NULL);
        ok = memcmp(&ref, &got, sizeof ref) == 0;
    }
    if (!ok) {
        if (num_bad < 10)
            printf("# json_number(\"%s\") = %zu, expected length %zu\n", s, l, want_len);
        num_bad++;
    }
}

static void digits(char *p, size_t *n, unsigned count, int first_nonzero)
{
    for (unsigned i = 0; i < count; i++)
        p[(*n)++] = (char)('0' + (i == 0 && first_nonzero ? 1 + rn(9) : rn(10)));
}

/* A random JSON number: mode 0 short (at most 17 digits, exponent +-30:
 * around the fast path's edges), 1 anything up to the 63-character limit. */
static size_t random_number(char *p, int mode)
{
    size_t n = 0;
    if (rn(2)) p[n++] = '-';
    unsigned total = mode == 0 ? 1 + rn(17) : 1 + rn(40);
    unsigned intd = rn(total + 1);
    if (intd == 0 || rn(4) == 0) {
        p[n++] = '0';
        intd = 0;
    } else {
        digits(p, &n, intd, 1);
    }
    unsigned fd = total - intd;
    if (intd == 0 && rn(3) == 0) { /* leading zeros after the point */
        p[n++] = '.';
        unsigned z = 1 + rn(mode == 0 ? 8 : 30);
        for (unsigned i = 0; i < z; i++)
            p[n++] = '0';
        digits(p, &n, fd ? fd : 1, 0);
    } else if (fd > 0) {
        p[n++] = '.';
        digits(p, &n, fd, 0);
    }
    if (rn(2)) {
        p[n++] = rn(2) ? 'e' : 'E';
        unsigned k = rn(3);
        if (k == 1) p[n++] = '+';
        if (k == 2) p[n++] = '-';
        unsigned ex = mode == 0 ? rn(31) : rn(3) == 0 ? rn(400) : rn(40);
        n += (size_t)sprintf(p + n, rn(8) == 0 ? "%03u" : "%u", ex);
    }
    p[n] = '\0';
    return n;
}

static void test_json_number(void)
{
    static const char *const valid[] = {
        "0",
        "-0",
        "0.0",
        "-0.0",
        "0e0",
        "-0E-5",
        "0e999999999",
        "0.000000000000000000000000",
        "1",
        "-1",
        "9",
        "10",
        "0.1",
        "0.2",
        "0.3",
        "1.5",
        "-2.25",
        "1e22",
        "1e23",
        "1e-22",
        "1e-23",
        "9007199254740992",
        "9007199254740993",
        "9007199254740991",
        "9007199254740993e-22",
        "9007199254740992e22",
        "9007199254740992e-22",
        "900719925474099.3",
        "4503599627370497.5",
        "123456789012345678",
        "1234567890123456789",
        "12345678901234567890",
        "18446744073709551615",
        "18446744073709551616",
        "99999999999999999999",
        "0.0000000000000000000001234567890123456789",
        "4.9e-324",
        "2.4703282292062327e-324",
        "2.4703282292062328e-324",
        "2.2250738585072011e-308",
        "2.2250738585072014e-308",
        "1.7976931348623157e308",
        "1.7976931348623158e308",
        "1.7976931348623159e308",
        "1e308",
        "1e309",
        "1e999",
        "-1e999",
        "1e-400",
        "-1e-400",
        "1e100",
        "1.0000000000000001e100",
        "2e100",
        "0.1e1",
        "100e-2",
        "7.0e+0",
        "3.14159265358979323846264338327950288",
        "1.00000000000000000000000000000000000000000000000000000000001",
        "5e-324",
        "1E+2",
        "123.456e-7",
        "0.30000000000000004",
        "8.98846567431158e307",
        "1.7e-308",
    };
    for (size_t i = 0; i < sizeof valid / sizeof valid[0]; i++)
        num_case(valid[i], strlen(valid[i]));
    /* refused: not the JSON grammar at the start */
    static const char *const bad[] = {"",   "-",    "+1",  ".5",       "01",  "-01",  "00",
                                      "1.", "1.e5", "1e",  "1e+",      "1E-", "-.5",  "e5",
                                      "x",  "-x",   "- 1", "Infinity", "NaN", "\"1\""};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++)
        num_case(bad[i], 0);
    /* a valid number followed by something else: its own length */
    num_case("1.5x", 3);
    num_case("-0]", 2);
    num_case("12,3", 2);
    num_case("1e5.5", 3);
    num_case("0.25 ", 4);
    num_case("01.5", 0);
    num_case("0x10", 1);
    /* the 63-character limit (cJSON's) */
    char big[100];
    memset(big, '1', 63);
    big[63] = '\0';
    num_case(big, 63);
    memset(big, '1', 64);
    big[64] = '\0';
    num_case(big, 0);
    /* not NUL-terminated: the length given is respected */
    double x = 0;
    check(json_number("125", 2, &x) == 2 && x == 12, "json_number stops at n bytes");
    check(json_number("1.", 2, &x) == 0, "json_number refuses a point at the end of the bytes");
    check(json_number("-", 1, &x) == 0 && json_number("", 0, &x) == 0, "json_number: no digits");

    unsigned long runs = 0;
    char s[200];
    for (int mode = 0; mode < 2; mode++) {
        for (long i = 0; i < (mode == 0 ? 2000000 : 500000); i++) {
            size_t n = random_number(s, mode);
            num_case(s, n <= 63 ? n : 0);
            runs++;
        }
    }
    /* integers around 2^53 and powers of ten around 1e22, with every exponent
     * from -30 to 30 */
    for (uint64_t m = (1ull << 53) - 40; m <= (1ull << 53) + 40; m++) {
        for (int e = -30; e <= 30; e++) {
            snprintf(s, sizeof s, "%llue%d", (unsigned long long)m, e);
            num_case(s, strlen(s));
            runs++;
        }
    }
    /* 16 to 19 digits over 10^1..10^22 (the exact integer check of
     * near_quotient), and exact ties between two doubles near 2^52 ((2M + 1)
     * 2^(E-1) for E = -1, -2: 18 or 19 digits; left to strtod, as every tie
     * of at most 19 digits is) and their neighbours one unit off */
    for (long i = 0; i < 1000000; i++) {
        unsigned nd = 16 + rn(4), k = 1 + rn(22);
        char dg[24];
        size_t dn = 0;
        digits(dg, &dn, nd, 1);
        dg[dn] = '\0';
        if (nd == 19 && dg[0] > '1') dg[0] = '1'; /* stays below 2^64 */
        if (nd > k) {                             /* ddd.ddd */
            snprintf(s, sizeof s, "%.*s.%s", (int)(nd - k), dg, dg + nd - k);
        } else { /* 0.000ddd */
            size_t q = 0;
            s[q++] = '0';
            s[q++] = '.';
            for (size_t z = nd; z < k; z++)
                s[q++] = '0';
            memcpy(s + q, dg, nd + 1);
        }
        num_case(s, strlen(s));
        runs++;
    }
    for (long i = 0; i < 200000; i++) {
        uint64_t M = (1ull << 52) + (rnd() & ((1ull << 52) - 1));
        int E = -1 - (int)rn(2), k = 1 - E;
        uint64_t d = (2 * M + 1) * (k == 2 ? 25u : 125u);
        for (int off = -1; off <= 1; off++) {
            char dg[32];
            int dn = snprintf(dg, sizeof dg, "%llu", (unsigned long long)(d + (uint64_t)off));
            snprintf(s, sizeof s, "%.*s.%s", dn - k, dg, dg + dn - k);
            num_case(s, strlen(s));
            runs++;
        }
    }
    for (int e = -330; e <= 330; e++) {
        snprintf(s, sizeof s, "1e%d", e);
        num_case(s, strlen(s));
        snprintf(s, sizeof s, "-4.9406564584124654e%d", e);
        num_case(s, strlen(s));
        runs += 2;
    }
    printf("# json_number: %lu random and edge strings compared with strtod\n", runs);
    checkf(num_bad == 0, "json_number equals strtod bit for bit and the JSON grammar (%lu bad)",
           num_bad);
}

/* ---- scene_parse, fast against general ------------------------------------ */

struct buf {
    char *p;
    size_t n, cap;
};

static void put(struct buf *b, const char *s)
{
    size_t l = strlen(s);
    if (b->n + l + 1 > b->cap) {
        b->cap = (b->n + l + 1) * 2;
        b->p = realloc(b->p, b->cap);
        if (!b->p) abort();
    }
    memcpy(b->p + b->n, s, l + 1);
    b->n += l;
}

static const char *ws(void)
{
    static const char *const w[] = {"", "", "", " ", "\n", "\t", "\r\n  ", " "};
    return w[rn(8)];
}

static void put_number(struct buf *b)
{
    static const char *const special[] = {"0",      "-0",
                                          "1",      "0.5",
                                          "-2",     "1e999",
                                          "-1e999", "1e100",
                                          "-1e100", "1.0000000000000001e100",
                                          "2e100",  "1e-400",
                                          "1e22",   "9007199254740993",
                                          "3",      "0.1",
                                          "1E2",    "-0.0",
                                          "7",      "1.5e-7"};
    char s[128];
    unsigned k = rn(10);
    if (k < 4) {
        put(b, special[rn(sizeof special / sizeof special[0])]);
    } else if (k < 9) {
        random_number(s, 0);
        put(b, s);
    } else {
        random_number(s, 1);
        put(b, s);
    }
}

/* A value that is not a number, for a coordinate or a point. */
static void put_other(struct buf *b)
{
    static const char *const o[] = {"null",      "true",  "\"x\"",       "[1,2]",
                                    "{}",        "[]",    "\"\\u0000\"", "[1,2,3]",
                                    "{\"a\":1}", "false", "[[1,2,3]]"};
    put(b, o[rn(sizeof o / sizeof o[0])]);
}

static void put_point(struct buf *b, int clean)
{
    unsigned n = clean || rn(20) ? 3 : rn(5);
    put(b, "[");
    for (unsigned i = 0; i < n; i++) {
        put(b, ws());
        if (!clean && rn(60) == 0)
            put_other(b);
        else if (rn(15) == 0)
            put(b, rn(2) ? "0" : "1"); /* the centre is often [0,0,0] or [1,1,1] */
        else
            put_number(b);
        put(b, ws());
        if (i + 1 < n) put(b, ",");
    }
    put(b, "]");
}

/* A random scene document for /v1/intensities; clean: likely valid. */
static void random_doc(struct buf *b, int clean)
{
    b->n = 0;
    put(b, "");
    const char *parts[6];
    size_t np = 0;
    char sphere[200];
    snprintf(sphere, sizeof sphere, "\"sphere\":%s{\"center\":[%s,%s,%s],\"radius\":%s}", ws(),
             rn(3) ? "0" : "1", rn(3) ? "0" : "1", rn(3) ? "0" : "1", rn(10) ? "1" : "0");
    if (rn(20)) parts[np++] = sphere;
    if (rn(3) == 0) parts[np++] = "\"terms\":true";
    if (rn(4) == 0) parts[np++] = "\"lights\":[{\"type\":\"point\",\"position\":[3,3,3]}]";
    if (!clean && rn(8) == 0) parts[np++] = "\"bogus\":1";
    if (!clean && rn(12) == 0) parts[np++] = "\"camera\":{\"eye\":[0,0,0],\"look_at\":[0,0,0]}";
    if (!clean && rn(12) == 0) parts[np++] = "\"extra\":{\"points\":[[1,2,3]]}";
    size_t at_points = rn((unsigned)np + 1);
    int points_twice = !clean && rn(25) == 0;
    put(b, "{");
    put(b, ws());
    int first = 1;
    for (size_t i = 0; i <= np; i++) {
        if (i == at_points) {
            for (int t = 0; t < 1 + points_twice; t++) {
                if (!first) put(b, ",");
                first = 0;
                put(b, rn(10) ? "\"points\"" : "\"po\\u0069nts\"");
                put(b, ws());
                put(b, ":");
                put(b, ws());
                if (!clean && rn(30) == 0) {
                    put_other(b);
                } else {
                    put(b, "[");
                    unsigned count = clean || rn(20) ? 1 + rn(6) : 0;
                    for (unsigned k = 0; k < count; k++) {
                        put(b, ws());
                        put_point(b, clean);
                        put(b, ws());
                        if (k + 1 < count) put(b, ",");
                    }
                    put(b, "]");
                }
            }
        }
        if (i < np) {
            if (!first) put(b, ",");
            first = 0;
            put(b, parts[i]);
        }
        put(b, ws());
    }
    put(b, "}");
    if (!clean && rn(6) == 0) { /* one byte changed, or cut short */
        static const char bytes[] = "[]{},:\"0123456789eE.+- \tx\\";
        size_t pos = rn((unsigned)b->n);
        if (rn(4) == 0)
            b->n = pos;
        else
            b->p[pos] = bytes[rn(sizeof bytes - 1)];
        b->p[b->n] = '\0';
    }
}

static int same_scene(const struct scene *a, const struct scene *b)
{
    if (a->npoints != b->npoints || a->terms != b->terms) return 0;
    if (a->core.nlights != b->core.nlights) return 0;
    if (a->npoints && memcmp(a->points, b->points, a->npoints * sizeof *a->points) != 0) return 0;
    if (a->core.nlights && memcmp(a->lights, b->lights, a->core.nlights * sizeof *a->lights) != 0)
        return 0;
    struct phong_scene x = a->core, y = b->core;
    x.lights = y.lights = NULL;
    return memcmp(&x, &y, sizeof x) == 0;
}

static unsigned long cmp_bad;

/* Both paths on one body: the same outcome; returns 1 when the fast reader
 * took the points (json_check_opts says so). */
static int compare(const char *body, size_t len, enum scene_endpoint ep, const struct limits *lim)
{
    struct scene f, g;
    struct problem pf, pg;
    memset(&pf, 0, sizeof pf);
    memset(&pg, 0, sizeof pg);
    int rf = scene_parse(body, len, ep, lim, &f, &pf);
    int rg = scene_parse_general(body, len, ep, lim, &g, &pg);
    int ok = rf == rg;
    if (ok && rf == 0)
        ok = same_scene(&f, &g);
    else if (ok)
        ok = pf.status == pg.status && strcmp(pf.pointer, pg.pointer) == 0 &&
             strcmp(pf.detail, pg.detail) == 0 && f.points == NULL && f.lights == NULL;
    /* json_check alone: the same verdict and count either way */
    struct json_check ja, jb;
    struct problem qa, qb;
    memset(&qa, 0, sizeof qa);
    memset(&qb, 0, sizeof qb);
    int ca = json_check_opts(body, len, JSON_CHECK_FAST_POINTS, NULL, &ja, &qa);
    int cb = json_check_opts(body, len, 0, NULL, &jb, &qb);
    int taken = ca == 0 && ja.points != NULL;
    if (ca != cb || (ca == 0 && ja.nvalues != jb.nvalues) ||
        (ca != 0 && (qa.status != qb.status || strcmp(qa.detail, qb.detail) != 0 ||
                     strcmp(qa.pointer, qb.pointer) != 0)))
        ok = 0;
    if (ca == 0) {
        json_check_free(&ja);
    }
    if (cb == 0) json_check_free(&jb);
    if (!ok) {
        if (cmp_bad < 5)
            printf("# differs: %.300s\n#   fast %d %d '%s' %s\n#   general %d %d '%s' %s\n", body,
                   rf, pf.status, pf.pointer, pf.detail, rg, pg.status, pg.pointer, pg.detail);
        cmp_bad++;
    }
    if (rf == 0) scene_free(&f);
    if (rg == 0) scene_free(&g);
    return taken;
}

static void test_fast_vs_general(void)
{
    struct buf b = {0};
    unsigned long docs = 0, taken = 0, valid = 0;
    for (long i = 0; i < 60000; i++) {
        random_doc(&b, i % 3 == 0);
        struct limits lim = limits_default();
        if (rn(4) == 0) lim.max_points = 1 + rn(4);
        enum scene_endpoint ep = rn(10) ? SCENE_FOR_INTENSITIES : SCENE_FOR_RENDER;
        taken += (unsigned long)compare(b.p, b.n, ep, &lim);
        struct scene sc;
        struct problem pb;
        memset(&pb, 0, sizeof pb);
        if (scene_parse(b.p, b.n, ep, &lim, &sc, &pb) == 0) {
            valid++;
            scene_free(&sc);
        }
        docs++;
    }
    printf("# fast vs general: %lu documents, %lu valid, fast reader took %lu\n", docs, valid,
           taken);
    checkf(cmp_bad == 0,
           "scene_parse (fast points) and scene_parse_general agree on %lu random "
           "documents: outcome, problem, scene bit for bit (%lu differ)",
           docs, cmp_bad);
    checkf(taken > docs / 4 && valid > docs / 10,
           "the random documents exercise the fast reader (%lu taken, %lu valid)", taken, valid);

    /* one large document: valid, then with its last number out of range,
     * then a string in the last point */
    b.n = 0;
    put(&b, "{\"sphere\":{\"center\":[0,0,0],\"radius\":1},\"points\":[");
    char s[128];
    for (int i = 0; i < 100000; i++) {
        put(&b, i ? ",[" : "[");
        for (int k = 0; k < 3; k++) {
            random_number(s, 0);
            put(&b, s);
            put(&b, k < 2 ? "," : "]");
        }
    }
    put(&b, "],\"terms\":true}");
    struct limits lim = limits_default();
    unsigned long before = cmp_bad;
    check(compare(b.p, b.n, SCENE_FOR_INTENSITIES, &lim) == 1 && cmp_bad == before,
          "100 000 points: the fast reader takes them, same scene as the general path");
    char *tail = strstr(b.p, "],\"terms\"");
    size_t cut = (size_t)(tail - b.p) - 1; /* the last point's closing ']' */
    char *mod = malloc(b.n + 16);
    memcpy(mod, b.p, cut);
    strcpy(mod + cut, ",1e999]],\"terms\":true}");
    /* the last point now has 4 numbers: a 422 at /points/99999 */
    struct scene sc;
    struct problem pb;
    memset(&pb, 0, sizeof pb);
    int rc = scene_parse(mod, strlen(mod), SCENE_FOR_INTENSITIES, &lim, &sc, &pb);
    check(rc == -1 && pb.status == 422 && strcmp(pb.pointer, "/points/99999") == 0,
          "a 4-number last point: 422 at /points/99999");
    compare(mod, strlen(mod), SCENE_FOR_INTENSITIES, &lim);
    /* the last point's last number replaced by 1e999: not finite */
    char *lastc = mod + cut;
    while (lastc[-1] != ',')
        lastc--;
    size_t keep = (size_t)(lastc - mod);
    strcpy(mod + keep, "1e999]],\"terms\":true}");
    memset(&pb, 0, sizeof pb);
    rc = scene_parse(mod, strlen(mod), SCENE_FOR_INTENSITIES, &lim, &sc, &pb);
    check(rc == -1 && pb.status == 422 && strcmp(pb.pointer, "/points/99999/2") == 0 &&
              strstr(pb.detail, "finite") != NULL,
          "1e999 as the last number: 422 at /points/99999/2 (not finite)");
    lim.max_points = 99999;
    compare(b.p, b.n, SCENE_FOR_INTENSITIES, &lim);
    memset(&pb, 0, sizeof pb);
    rc = scene_parse(b.p, b.n, SCENE_FOR_INTENSITIES, &lim, &sc, &pb);
    check(rc == -1 && pb.status == 422 && strcmp(pb.pointer, "/points") == 0,
          "100 000 points over a limit of 99 999: 422 at /points");
    checkf(cmp_bad == before, "the large documents agree both ways (%lu differ)", cmp_bad - before);
    free(mod);
    free(b.p);
}

/* ---- the threaded points reader against one thread --------------------- */

static unsigned long thr_bad;
/* threads that ran during the last same_threaded(), over its 2, 3, 4 and 8 */
static unsigned long thr_ran;

/* json_check_opts with 2, 3, 4 and 8 point threads gives what it gives with
 * one: the same outcome, points (bit for bit), ordinals, patched text and
 * notes, or the same problem. Returns 1 when one thread's fast reader took
 * the points. */
static int same_threaded(const char *body, size_t len)
{
    struct json_check one, many;
    struct problem p1, pn;
    memset(&p1, 0, sizeof p1);
    unsigned long ran0 = pool_worker_tasks(tpool);
    int r1 = json_check_opts(body, len, JSON_CHECK_FAST_POINTS, tpool, &one, &p1);
    unsigned long ran1 = pool_worker_tasks(tpool);
    if (ran1 != ran0) {
        printf("# one point thread gave %lu tasks to the workers\n", ran1 - ran0);
        thr_bad++;
    }
    static const unsigned threads[] = {2, 3, 4, 8};
    for (size_t t = 0; t < sizeof threads / sizeof threads[0]; t++) {
        memset(&pn, 0, sizeof pn);
        int rn_ = json_check_opts(
            body, len, JSON_CHECK_FAST_POINTS | JSON_CHECK_POINT_THREADS(threads[t]), tpool, &many,
            &pn);
        int same = r1 == rn_;
        if (same && r1 == 0) {
            same = one.npoints == many.npoints && one.points_ordinal == many.points_ordinal &&
                   one.nvalues == many.nvalues && one.nnotes == many.nnotes &&
                   one.patched_len == many.patched_len && (!one.points) == (!many.points) &&
                   (!one.points ||
                    !memcmp(one.points, many.points, one.npoints * sizeof *one.points)) &&
                   (!one.patched) == (!many.patched) &&
                   (!one.patched || !memcmp(one.patched, many.patched, one.patched_len)) &&
                   (!one.nnotes || !memcmp(one.notes, many.notes, one.nnotes * sizeof *one.notes));
            json_check_free(&many);
        } else if (same) {
            same = p1.status == pn.status && !strcmp(p1.detail, pn.detail) &&
                   !strcmp(p1.pointer, pn.pointer);
        } else if (rn_ == 0) {
            json_check_free(&many);
        }
        if (!same) {
            if (thr_bad < 5)
                printf("# %u point threads differ from one (rc %d vs %d)\n", threads[t], rn_, r1);
            thr_bad++;
        }
    }
    thr_ran = pool_worker_tasks(tpool) - ran1;
    int taken = r1 == 0 && one.points != NULL;
    if (r1 == 0) json_check_free(&one);
    return taken;
}

static void put_points(struct buf *b, int count)
{
    char s[128];
    for (int i = 0; i < count; i++) {
        put(b, i ? ",[" : "[");
        for (int k = 0; k < 3; k++) {
            random_number(s, 0);
            put(b, s);
            put(b, k < 2 ? "," : "]");
        }
    }
}

static void test_point_threads(void)
{
    tpool = pool_create(7);
    check(tpool != NULL, "a pool of 7 workers for the point threads");
    struct buf b = {0};
    const char *head = "{\"sphere\":{\"center\":[0,0,0],\"radius\":1},\"points\":[";
    put(&b, head);
    put_points(&b, 100000);
    put(&b, "]}");
    check(b.n > (2u << 20), "the threaded reader's documents are over its 1 MiB threshold");
    check(same_threaded(b.p, b.n),
          "100 000 points, the last member: read fast, the same with 2-8 threads");
    checkf(thr_ran > 0,
           "and 2, 3, 4 and 8 point threads really ran runs on the pool's workers (%lu)", thr_ran);

    /* a short points array, then 3 MB of a string full of '[': every cut
     * falls after the array */
    b.n = 0;
    put(&b, head);
    put_points(&b, 1000);
    put(&b, "],\"note\":\"");
    for (int i = 0; i < 100000; i++)
        put(&b, "[1,2,3],[[4],5,6] [ ");
    put(&b, "\"}");
    check(same_threaded(b.p, b.n), "a short array before a long string of brackets: the same");

    /* ... or 3 MB of arrays of triples in another member, which the cut runs
     * read as points (and must not be used) */
    b.n = 0;
    put(&b, head);
    put_points(&b, 1000);
    put(&b, "],\"more\":[");
    put_points(&b, 100000);
    put(&b, "]}");
    check(same_threaded(b.p, b.n), "a short array before a long array of triples: the same");

    /* the points array wide of spaces where a cut may fall */
    b.n = 0;
    put(&b, head);
    put_points(&b, 20000);
    for (int i = 0; i < 40000; i++)
        put(&b, "                                                  \n");
    put(&b, ",");
    put_points(&b, 20000);
    put(&b, "]}");
    check(same_threaded(b.p, b.n), "2 MB of spaces between two points: the same");
    checkf(thr_ran > 0, "and more than one thread read them (%lu more)", thr_ran);

    /* something the fast reader refuses, at a few places: each of those
     * documents is read (or refused) exactly as with one thread */
    static const char *const bad[] = {"[1,2,3,4]", "[[1],2,3]", "[1,2]", "[1,2,\"x\"]",
                                      "[1,2,01]",  "[1,2,3]]",  "{}",    "[1,2,1e999]"};
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        for (int where = 1; where <= 9; where += 4) {
            b.n = 0;
            put(&b, head);
            put_points(&b, 10000 * where);
            put(&b, ",");
            put(&b, bad[k]);
            put(&b, ",");
            put_points(&b, 10000 * (10 - where));
            put(&b, "],\"terms\":true}");
            same_threaded(b.p, b.n);
        }
    }
    checkf(thr_bad == 0,
           "2, 3, 4 and 8 point threads: the same outcome as one on every document (%lu differ)",
           thr_bad);

    /* out of memory in any of the first allocations: the same outcome as
     * one thread would have had, or a clean failure (leaks: ASan) */
    b.n = 0;
    put(&b, head);
    put_points(&b, 60000);
    put(&b, "]}");
    int clean = 1;
    for (long k = 0; k < 40; k++) {
        struct json_check jc;
        struct problem pb;
        memset(&pb, 0, sizeof pb);
        mem_fail_after(k);
        int rc = json_check_opts(b.p, b.n, JSON_CHECK_FAST_POINTS | JSON_CHECK_POINT_THREADS(2),
                                 tpool, &jc, &pb);
        mem_fail_after(-1);
        if (rc == 0) {
            clean &= jc.npoints == 0 || jc.npoints == 60000;
            json_check_free(&jc);
        } else {
            clean &= pb.status == 500;
        }
    }
    check(clean, "an allocation failure with 2 point threads: all the points or a 500");
    free(b.p);
    pool_destroy(tpool);
    tpool = NULL;
}

int main(void)
{
    test_json_number();
    test_fast_vs_general();
    test_point_threads();
    return test_report("test_fastparse");
}
