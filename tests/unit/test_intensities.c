/* test_intensities.c -- every printed double reads back as itself; the JSON shape. */
#include <float.h>
#include <math.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "util/alloc.h"
#include "util/pool.h"
#include "output/intensities.h"
#include "../testhelp.h"

/* ref_format_double and ref_to_json: the contract's rule by libc alone, no
 * code of src/ (see the file). */
#include "intensities_ref.inc"

/* the printer's threads */
static struct pool *tpool;

static uint64_t rng = 0x9e3779b97f4a7c15ull;
static uint64_t next(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return rng;
}

static double from_bits(uint64_t b)
{
    double d;
    memcpy(&d, &b, sizeof d);
    return d;
}

static int same(double a, double b) { return memcmp(&a, &b, sizeof a) == 0; }

/* Significant digits of a printed number: mantissa digits without leading
 * or trailing zeros. */
static int sigdigits(const char *s)
{
    char d[64];
    int n = 0;
    for (; *s && *s != 'e' && *s != 'E'; s++)
        if (*s >= '0' && *s <= '9' && n < 63) d[n++] = *s;
    int a = 0;
    while (a < n && d[a] == '0') a++;
    while (n > a && d[n - 1] == '0') n--;
    return n - a;
}

/* Prints v, reads it back, checks it is a valid JSON number and the same bits,
 * and not longer than the shortest of %.15g/%.16g/%.17g that round-trips. */
static int roundtrip(double v, int *longer)
{
    char buf[INTENSITIES_DOUBLE_MAX + 1];
    size_t n = intensities_format_double(v, buf);
    if (n != strlen(buf) || n > INTENSITIES_DOUBLE_MAX) return 0;
    char *end;
    double r = strtod(buf, &end);
    if (*end || !same(r, v)) return 0;
    /* JSON number grammar: -? (0 | [1-9][0-9]*) (. [0-9]+)? ([eE] [+-]? [0-9]+)? */
    const char *p = buf;
    if (*p == '-') p++;
    if (*p == '0') p++;
    else if (*p >= '1' && *p <= '9') while (*p >= '0' && *p <= '9') p++;
    else return 0;
    if (*p == '.') {
        p++;
        if (!(*p >= '0' && *p <= '9')) return 0;
        while (*p >= '0' && *p <= '9') p++;
    }
    if (*p == 'e' || *p == 'E') {
        p++;
        if (*p == '+' || *p == '-') p++;
        if (!(*p >= '0' && *p <= '9')) return 0;
        while (*p >= '0' && *p <= '9') p++;
    }
    if (*p) return 0;
    if (longer) {
        char ref[40];
        for (int prec = 15; prec <= 17; prec++) {
            snprintf(ref, sizeof ref, "%.*g", prec, v);
            if (strtod(ref, NULL) == v) break;
        }
        if (sigdigits(buf) > sigdigits(ref)) {
            if (*longer < 3) printf("# longer: %s vs %s\n", buf, ref);
            (*longer)++;
        }
    }
    return 1;
}

/* ---- the current printer against the reference ------------------------- */

static long diff_count, diff_bad;

static void diff_one(double v)
{
    char a[INTENSITIES_DOUBLE_MAX + 1], b[INTENSITIES_DOUBLE_MAX + 1];
    size_t na = intensities_format_double(v, a), nb = ref_format_double(v, b);
    diff_count++;
    if (na != nb || memcmp(a, b, na + 1)) {
        if (diff_bad < 5) printf("# %a: printed %s, the reference %s\n", v, a, b);
        diff_bad++;
    }
}

static void diff_both(double v)
{
    diff_one(v);
    diff_one(-v);
}

static void test_against_reference(void)
{
    /* the values a shaded point gives most: in [0, 1] */
    for (long i = 0; i < 4000000; i++) diff_one((double)(next() >> 11) * 0x1p-53);
    for (long i = 0; i < 1000000; i++) diff_one((double)(next() >> 40) * 0x1p-24); /* short */
    /* every magnitude the fast path takes, and around its edges */
    for (long i = 0; i < 2000000; i++)
        diff_both(ldexp((double)(next() >> 11) * 0x1p-53, (int)(next() % 200) - 100));
    for (long i = 0; i < 500000; i++) /* 1e14 .. 1e17: the ties format_general rounds */
        diff_one((double)(next() % 100000000000000000ull) + (double)(next() % 4) * 0.25);
    for (long i = 0; i < 300000; i++) { /* decimals of few digits: 15-digit ties */
        double d = (double)(next() % 1000000) / pow(10, (double)(next() % 12));
        diff_both(d);
        diff_both(nextafter(d, 0));
        diff_both(nextafter(d, 2 * d + 1));
    }
    /* random bit patterns: every exponent, subnormals, the slow path */
    for (long i = 0; i < 300000; i++) {
        uint64_t bits = next();
        double v;
        memcpy(&v, &bits, sizeof v);
        if (isfinite(v)) diff_one(v);
    }
    /* powers of ten and two, their neighbours, the ends of the range */
    for (int k = -325; k <= 308; k++) {
        double p = pow(10, k);
        diff_both(p);
        diff_both(nextafter(p, 0));
        diff_both(nextafter(p, INFINITY));
    }
    for (int k = -1074; k <= 1023; k++) {
        double p = ldexp(1, k);
        diff_both(p);
        diff_both(nextafter(p, 0));
        diff_both(nextafter(p, INFINITY));
        diff_both(3 * p);
    }
    static const double edges[] = {0.0,  1.0, 0.5,  0.1,     0.2,     0.3,  1.0 / 3, 2.0 / 3,
                                   1e16, 1e17, 1e15, 9e15,   1e21,    1e22, 1e23,    DBL_MAX,
                                   DBL_MIN, DBL_EPSILON, 4.9406564584124654e-324,
                                   2.225073858507201e-308, 9007199254740993.0,
                                   9007199254740992.0, 0.30000000000000004, 1e-11, 1e-12,
                                   9.999999999999999e-12, 0.999999999999999, 0.9999999999999999,
                                   1.0000000000000002, 123.456, 76.5, 255.0, 65535.0};
    for (size_t i = 0; i < sizeof edges / sizeof edges[0]; i++) {
        diff_both(edges[i]);
        diff_both(nextafter(edges[i], 0));
        diff_both(nextafter(edges[i], INFINITY));
    }
    diff_one(NAN);
    diff_one(INFINITY);
    diff_one(-INFINITY);
    checkf(diff_bad == 0, "%ld doubles (random, in [0,1] and over 2^-100..2^100, "
           "ties, short decimals, bit patterns, powers of 2 and 10 and their neighbours) print "
           "exactly as the reference printer (%ld differ)", diff_count, diff_bad);

    /* whole bodies: rgb only, with terms, a NULL member, 0..3 points and
     * 300 001, on 1 to 4 threads */
    size_t np = 300001;
    double(*t)[3] = mem_alloc(5 * np * sizeof *t);
    for (size_t i = 0; i < 5 * np; i++)
        for (int c = 0; c < 3; c++) {
            uint64_t r = next();
            /* clamped 1s and 0s, as in rgb, and values up to 4, as in terms */
            t[i][c] = r % 7 == 0   ? 1
                      : r % 7 == 1 ? 0
                                   : (double)(next() >> 11) * 0x1p-53 * (double)(r % 5);
        }
    struct phong_terms terms = {t + np, t + 2 * np, t + 3 * np, t + 4 * np};
    struct phong_terms holes = {t + np, NULL, t + 3 * np, NULL};
    static const size_t counts[] = {0, 1, 2, 3, 300001};
    int same = 1;
    for (size_t ci = 0; ci < sizeof counts / sizeof counts[0]; ci++) {
        for (int withterms = 0; withterms < 3; withterms++) {
            const struct phong_terms *tp = withterms == 0 ? NULL : withterms == 1 ? &terms : &holes;
            size_t nr, nn;
            /* the 300 001-point bodies (several million numbers) take their
             * numbers from the printer under test, checked number by number
             * above: what they check is the writer's layout and its split
             * over threads */
            char *ref = ref_to_json_with((const double(*)[3])t, counts[ci], tp,
                                         counts[ci] > 3 ? intensities_format_double
                                                        : ref_format_double,
                                         &nr);
            for (unsigned th = 1; th <= 4; th++) {
                char *got = intensities_to_json_mt((const double(*)[3])t, counts[ci], tp, th, tpool, NULL, &nn);
                int ok = ref && got && nr == nn && !memcmp(ref, got, nr + 1);
                if (!ok && same)
                    printf("# %zu points, terms %d, %u threads differ\n", counts[ci], withterms,
                           th);
                same &= ok;
                mem_free(got);
            }
            char *got = intensities_to_json((const double(*)[3])t, counts[ci], tp, &nn);
            same &= ref && got && nr == nn && !memcmp(ref, got, nr + 1);
            mem_free(got);
            free(ref);
        }
    }
    check(same, "whole bodies (0..3 and 300 001 points; no terms, terms, NULL members; 1 to 4 "
                "threads) are byte for byte the reference writer's");
    mem_free(t);
}

/* The pieces (what a streamed answer sends, block by block) joined are the
 * body, for any piece size, with and without terms (a NULL term too); a
 * flag set before printing gives NULL. */
static void test_pieces(void)
{
    size_t n = 1000;
    double(*v)[3] = mem_alloc(5 * n * sizeof *v);
    for (size_t i = 0; i < 5 * n; i++)
        for (int c = 0; c < 3; c++) v[i][c] = (double)(i * 3 + (size_t)c) / 7.0;
    struct phong_terms terms = {v + n, v + 2 * n, v + 3 * n, v + 4 * n};
    struct phong_terms holes = {v + n, NULL, v + 3 * n, NULL};
    static const size_t counts[] = {0, 1, 2, 999, 1000};
    static const size_t pers[] = {1, 7, 64, 999, 1000, 5000};
    int same = 1, cases = 0;
    for (size_t ci = 0; ci < sizeof counts / sizeof counts[0]; ci++)
        for (int wt = 0; wt < 3; wt++) {
            const struct phong_terms *tp = wt == 0 ? NULL : wt == 1 ? &terms : &holes;
            size_t len = 0;
            char *whole = intensities_to_json((const double(*)[3])v, counts[ci], tp, &len);
            for (size_t pi = 0; pi < sizeof pers / sizeof pers[0]; pi++) {
                struct intensities_doc d;
                intensities_doc_init(&d, (const double(*)[3])v, counts[ci], tp, pers[pi]);
                size_t np = intensities_doc_pieces(&d), at = 0;
                int ok = whole != NULL;
                /* printed last to first: any order, any thread */
                char **txt = mem_calloc(np, sizeof *txt);
                size_t *tl = mem_calloc(np, sizeof *tl);
                for (size_t k = np; k-- > 0;) {
                    txt[k] = mem_alloc(intensities_piece_room(&d, k));
                    tl[k] = intensities_piece(&d, k, txt[k]);
                }
                for (size_t k = 0; k < np && ok; k++) {
                    ok = at + tl[k] <= len && !memcmp(whole + at, txt[k], tl[k]);
                    at += tl[k];
                }
                ok &= at == len;
                /* the same pieces from their own triples only (a copy), on a
                 * doc whose sets are marks, not numbers (a streamed answer) */
                static double mark[1][3];
                struct phong_terms mt = {tp && tp->emission ? mark : NULL, tp && tp->ambient ? mark : NULL,
                                         tp && tp->diffuse ? mark : NULL, tp && tp->specular ? mark : NULL};
                struct intensities_doc dm;
                intensities_doc_init(&dm, (const double(*)[3])mark, counts[ci], tp ? &mt : NULL, pers[pi]);
                const double(*src[5])[3] = {(const double(*)[3])v, NULL, NULL, NULL, NULL};
                if (tp) {
                    src[1] = (const double(*)[3])tp->emission;
                    src[2] = (const double(*)[3])tp->ambient;
                    src[3] = (const double(*)[3])tp->diffuse;
                    src[4] = (const double(*)[3])tp->specular;
                }
                for (size_t k = 0; k < np && ok; k++) {
                    size_t a, b, set = intensities_piece_span(&dm, k, &a, &b);
                    double(*own)[3] = b > a ? mem_alloc((b - a) * sizeof *own) : NULL;
                    if (b > a) memcpy(own, src[set] + a, (b - a) * sizeof *own);
                    char *o = mem_alloc(intensities_piece_room(&dm, k));
                    size_t ol = intensities_piece_from(&dm, k, (const double(*)[3])own, o);
                    ok = ol == tl[k] && !memcmp(o, txt[k], ol);
                    mem_free(o);
                    mem_free(own);
                }
                for (size_t k = 0; k < np; k++) mem_free(txt[k]);
                mem_free(txt);
                mem_free(tl);
                same &= ok;
                cases++;
            }
            mem_free(whole);
        }
    checkf(same, "the pieces joined are the body, for every piece size, and each piece printed "
                 "from a copy of its own triples is the same (%d cases)", cases);
    atomic_int flag;
    atomic_init(&flag, 1);
    size_t len = 1;
    char *j = intensities_to_json_mt((const double(*)[3])v, n, &terms, 2, tpool, &flag, &len);
    check(j == NULL && len == 0, "a flag set while printing: no body");
    mem_free(v);
}

int main(void)
{
    mem_init_from_env();
    tpool = pool_create(3);
    test_against_reference();
    test_pieces();
    static const double fixed[] = {0.0, 1.0, 0.1, 0.2, 0.3, 0.7, 0.9, 1.0 / 3, 2.0 / 3, 0.5,
                                   1e-5, 1e-6, 1e-7, 123456789.0, 1e15, 1e16, 1e17, 1e21,
                                   1e22, 1e23, 1.7976931348623157e308, 2.2250738585072014e-308,
                                   4.9406564584124654e-324, 2.225073858507201e-308, 1e-300,
                                   9007199254740993.0, 9007199254740992.0, 0.30000000000000004,
                                   5e-324, 1e-16, 1e-15, 9.999999999999999e-17, 0.999999999999999,
                                   0.9999999999999999, 123.456, 76.5, 255.0, 65535.0};
    int all = 1;
    for (size_t i = 0; i < sizeof fixed / sizeof fixed[0]; i++) {
        int ok = roundtrip(fixed[i], NULL) && roundtrip(-fixed[i], NULL);
        if (!ok) printf("# failed for %.17g\n", fixed[i]);
        all &= ok;
    }
    check(all, "0, 1, 0.1, the tie backgrounds, powers of ten, DBL_MAX, DBL_MIN, the smallest subnormal and their negatives read back exactly");

    char buf[32];
    intensities_format_double(0.0, buf);
    check(!strcmp(buf, "0"), "0 is printed as 0");
    intensities_format_double(1.0, buf);
    check(!strcmp(buf, "1"), "1 is printed as 1");
    intensities_format_double(0.1, buf);
    check(!strcmp(buf, "0.1"), "0.1 is printed as 0.1 (shortest)");
    intensities_format_double(-0.0, buf);
    check(!strcmp(buf, "-0"), "-0 is printed as -0");
    intensities_format_double(NAN, buf);
    check(!strcmp(buf, "null"), "NaN (never produced by the core) is printed as null");

    /* random bit patterns over every exponent, and random values in [0, 1] */
    long bad = 0, n_rand = 0;
    int longer = 0;
    for (int i = 0; i < 300000; i++) {
        double v = from_bits(next() & ~(0x7ffull << 52 & 0) );
        if (!isfinite(v)) continue;
        n_rand++;
        if (!roundtrip(v, i < 100000 ? &longer : NULL)) {
            if (bad < 5) printf("# random bits %016llx failed\n", (unsigned long long)next());
            bad++;
        }
    }
    checkf(bad == 0, "%ld random bit patterns (all exponents, subnormals included) read back exactly (%ld failed)",
           n_rand, bad);
    bad = 0;
    for (int i = 0; i < 1000000; i++) {
        double v = (double)(next() >> 11) * 0x1p-53;
        if (!roundtrip(v, i < 100000 ? &longer : NULL)) bad++;
    }
    checkf(bad == 0, "1000000 random values in [0, 1) read back exactly (%ld failed)", bad);
    for (int i = 0; i < 200000; i++) {
        double v = (double)(next() >> 11) * 0x1p-53 * 0x1p-1070; /* subnormals */
        if (!roundtrip(v, NULL)) bad++;
        v = ldexp((double)(next() >> 11) * 0x1p-53, (int)(next() % 200) - 100);
        if (!roundtrip(v, NULL)) bad++;
    }
    checkf(bad == 0, "random subnormals and values 2^-100 .. 2^100 read back exactly (%ld failed)", bad);
    checkf(longer == 0, "never longer than the shortest of %%.15g/%%.16g/%%.17g that round-trips (%d longer)", longer);

    /* JSON shape */
    double rgb[2][3] = {{0, 0.5, 1}, {0.1, 0.25, 1e-7}};
    double em[2][3] = {{0}}, am[2][3] = {{0.2, 0.2, 0.2}, {0.2, 0.2, 0.2}}, di[2][3] = {{1.5, 2, 3}, {0, 0, 0}},
           sp[2][3] = {{7, 8, 9}, {0, 0, 0}};
    size_t len;
    char *j = intensities_to_json((const double(*)[3])rgb, 2, NULL, &len);
    check(j && !strcmp(j, "{\"rgb\":[[0,0.5,1],[0.1,0.25,1e-7]]}") && len == strlen(j),
          "rgb only: {\"rgb\":[[0,0.5,1],[0.1,0.25,1e-7]]}");
    if (j) printf("# %s\n", j);
    mem_free(j);
    struct phong_terms t = {em, am, di, sp};
    j = intensities_to_json((const double(*)[3])rgb, 2, &t, &len);
    check(j && strstr(j, ",\"terms\":{\"emission\":[[0,0,0],[0,0,0]],\"ambient\":[[0.2,0.2,0.2],[0.2,0.2,0.2]],"
                         "\"diffuse\":[[1.5,2,3],[0,0,0]],\"specular\":[[7,8,9],[0,0,0]]}}"),
          "terms: emission, ambient, diffuse, specular in that order");
    mem_free(j);
    /* allocation failure at each step: NULL (with length 0) or the whole body,
     * never a part; both seen */
    {
        size_t rl;
        char *want = ref_to_json((const double(*)[3])rgb, 2, &t, &rl);
        int nulls = 0, wholes = 0, parts = 0;
        for (long k = 0; k < 40; k++) {
            len = 12345;
            mem_fail_after(k);
            j = intensities_to_json((const double(*)[3])rgb, 2, &t, &len);
            mem_fail_after(-1);
            if (!j && len == 0) nulls++;
            else if (j && want && len == rl && !memcmp(j, want, rl + 1)) wholes++;
            else parts++;
            mem_free(j);
        }
        free(want);
        checkf(nulls > 0 && wholes > 0 && parts == 0,
               "allocation failure at each of the first 40 steps returns NULL with length 0 or "
               "the whole body (%d NULL, %d whole, %d neither)", nulls, wholes, parts);
    }

    /* 1 000 000 points print (how fast: make bench, bench/bench_print.c) */
    size_t np = 1000000;
    double(*pts)[3] = mem_alloc(np * sizeof *pts);
    for (size_t i = 0; i < np; i++)
        for (int c = 0; c < 3; c++) pts[i][c] = (double)(next() >> 11) * 0x1p-53;
    j = intensities_to_json((const double(*)[3])pts, np, NULL, &len);
    check(j != NULL && len == strlen(j) && !strncmp(j, "{\"rgb\":[[", 9) &&
              !strcmp(j + len - 3, "]]}"),
          "1000000 points print as one {\"rgb\":[[...]]} body");
    mem_free(j);
    /* the threaded printer: identical bytes for 1..4 threads, with and without terms */
    double(*tt)[3] = mem_alloc(4 * np * sizeof *tt);
    for (size_t i = 0; i < 4 * np; i++)
        for (int c = 0; c < 3; c++) tt[i][c] = (double)(next() >> 11) * 0x1p-50;
    struct phong_terms big = {tt, tt + np, tt + 2 * np, tt + 3 * np};
    size_t n1, n2;
    char *one = intensities_to_json((const double(*)[3])pts, 300001, &big, &n1);
    int same_bytes = one != NULL;
    for (unsigned th = 1; th <= 4; th++) {
        char *par = intensities_to_json_mt((const double(*)[3])pts, 300001, &big, th, tpool, NULL, &n2);
        same_bytes &= par && n1 == n2 && !memcmp(one, par, n1);
        mem_free(par);
    }
    mem_free(one);
    one = intensities_to_json((const double(*)[3])pts, 250000, NULL, &n1);
    char *par = intensities_to_json_mt((const double(*)[3])pts, 250000, NULL, 3, tpool, NULL, &n2);
    same_bytes &= one && par && n1 == n2 && !memcmp(one, par, n1);
    mem_free(one);
    mem_free(par);
    check(same_bytes, "the threaded printer writes the same bytes as the single-threaded one (1..4 threads, terms or not)");
    mem_free(tt);
    mem_free(pts);
    pool_destroy(tpool);
    return test_report("test_intensities");
}
