/* intensities_ref.inc -- src/intensities.c as of commit fe64789, verbatim but for
 * the include path: the reference for test_intensities.c's differential test
 * of the faster printer (included under renamed symbols). Do not edit. */
/* intensities.c -- the /v1/intensities JSON writer and its exact double printer.
 *
 * Printing 3 million doubles with snprintf("%.17g") and checking each shorter
 * form with strtod costs a few microseconds a number -- seconds for a
 * 1 000 000-point request, far more than the shading. The usual magnitudes
 * take a fast path instead: v = m * 2^e (53-bit m), so v * 10^p = m * 5^p *
 * 2^(e+p) is computed as a 128-bit integer and rounded (half even) exactly,
 * for p digits of 15, 16 and 17. The 15- and 16-digit candidates are checked
 * with Clinger's fast path (an integer below 2^53 and a power of ten up to
 * 1e22 are both exact doubles, so one IEEE division or multiplication rounds
 * correctly); the 17-digit one needs no check (17 correctly rounded digits
 * always round-trip). Everything else falls back to snprintf + strtod.
 */
#include "output/intensities.h"

#include <math.h>
#include <pthread.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "util/alloc.h"
#include "util/body.h"

#include "util/decimal_tables.h"

/* round_half_even(m * 2^e * 10^p) as an integer, or UINT64_MAX when it
 * cannot be computed here (then the caller falls back). m < 2^53. */
static uint64_t scaled(uint64_t m, int e, int p)
{
    u128 x;
    int sh;
    if (p >= 0) {
        if (p > 32) return UINT64_MAX;
        x = (u128)m * pow5_u64[p > 27 ? 27 : p];
        if (p > 27) x *= pow5_u64[p - 27]; /* < 2^53 * 5^32 < 2^128 */
        sh = e + p;
        if (sh >= 0) {
            if (sh >= 64 || x >> (64 - sh)) return UINT64_MAX;
            x <<= sh;
            return x >> 64 ? UINT64_MAX : (uint64_t)x;
        }
        int s = -sh;
        if (s >= 128) return UINT64_MAX;
        u128 q = x >> s, rem = x - (q << s), half = (u128)1 << (s - 1);
        if (rem > half || (rem == half && (q & 1))) q++;
        return q >> 64 ? UINT64_MAX : (uint64_t)q;
    }
    /* p < 0: v >= 1e17 or so; m * 2^e must fit in 128 bits, 10^-p in 64 */
    if (-p > 19 || e < 0 || e > 74) return UINT64_MAX;
    x = (u128)m << e;
    uint64_t d = pow10_u64[-p];
    u128 q = x / d, rem = x - q * d;
    u128 half2 = (u128)d; /* compare 2 * rem with d */
    if (2 * rem > half2 || (2 * rem == half2 && (q & 1))) q++;
    return q >> 64 ? UINT64_MAX : (uint64_t)q;
}

static const char digits2[201] = "00010203040506070809101112131415161718192021222324"
                                 "25262728293031323334353637383940414243444546474849"
                                 "50515253545556575859606162636465666768697071727374"
                                 "75767778798081828384858687888990919293949596979899";

/* Writes the decimal digits of d (no leading zeros) so that they end at
 * end (exclusive); returns a pointer to the first. Two digits a step, in
 * 32-bit halves (d < 10^19). */
static char *utoa_back(uint64_t d, char *end)
{
    char *o = end;
    if (d >= 100000000u) {
        uint32_t lo = (uint32_t)(d % 100000000u);
        d /= 100000000u;
        for (int i = 0; i < 4; i++) {
            unsigned r = lo % 100;
            lo /= 100;
            *--o = digits2[2 * r + 1];
            *--o = digits2[2 * r];
        }
        if (d >= 100000000u) {
            lo = (uint32_t)(d % 100000000u);
            d /= 100000000u;
            for (int i = 0; i < 4; i++) {
                unsigned r = lo % 100;
                lo /= 100;
                *--o = digits2[2 * r + 1];
                *--o = digits2[2 * r];
            }
        }
    }
    uint32_t x = (uint32_t)d;
    while (x >= 100) {
        unsigned r = x % 100;
        x /= 100;
        *--o = digits2[2 * r + 1];
        *--o = digits2[2 * r];
    }
    if (x >= 10) {
        *--o = digits2[2 * x + 1];
        *--o = digits2[2 * x];
    } else {
        *--o = (char)('0' + x);
    }
    return o;
}

/* The digits dig[0..n) (n <= 17; dig readable for 48 bytes) with the
 * leading one at 10^k, as a JSON number written at o (writable for
 * SLACK bytes, NUL-terminated): positional for -5 <= k <= 20 (-4 for numbers
 * of more than 4 digits, where the exponent form is shorter), else
 * d.ddde[+-]XX. Constant-size copies (inlined) rather than exact ones: the
 * bytes past the number are scratch. Returns the length. */
#define SLACK 64
static size_t layout(const char *dig, int n, int k, bool neg, char *o0)
{
    char *o = o0;
    if (neg) *o++ = '-';
    if (k <= 20 && (k >= -4 || (k == -5 && n <= 4))) {
        if (k < 0) {
            o[0] = '0';
            o[1] = '.';
            memset(o + 2, '0', 4);
            memcpy(o + 1 - k, dig, 24);
            o += 1 - k + n;
        } else if (n <= k + 1) {
            memcpy(o, dig, 24);
            memset(o + n, '0', 24);
            o += k + 1;
        } else {
            memcpy(o, dig, 24);
            o[k + 1] = '.';
            memcpy(o + k + 2, dig + k + 1, 24);
            o += n + 1;
        }
    } else {
        o[0] = dig[0];
        if (n > 1) {
            o[1] = '.';
            memcpy(o + 2, dig + 1, 24);
            o += n + 1;
        } else {
            o += 1;
        }
        *o++ = 'e';
        *o++ = k < 0 ? '-' : '+';
        int ak = k < 0 ? -k : k;
        if (ak >= 100) *o++ = (char)('0' + ak / 100);
        if (ak >= 10) *o++ = (char)('0' + ak / 10 % 10);
        *o++ = (char)('0' + ak % 10);
    }
    *o = '\0';
    return (size_t)(o - o0);
}

/* snprintf with 15, 16, 17 digits, keeping the first that strtod reads back. */
static size_t format_slow(double v, char *buf)
{
    for (int prec = 15; prec <= 17; prec++) {
        int n = snprintf(buf, INTENSITIES_DOUBLE_MAX + 1, "%.*g", prec, v);
        if (n < 0 || n > INTENSITIES_DOUBLE_MAX) break;
        if (prec == 17 || strtod(buf, NULL) == v) return (size_t)n;
    }
    return (size_t)snprintf(buf, INTENSITIES_DOUBLE_MAX + 1, "%.17g", v);
}

/* Does the decimal c * 10^-p read back as v = m * 2^e, decided exactly in
 * integers? With s = -(e + p) > 0 and P = m 5^p, v * 10^p = P / 2^s and half
 * an ulp of v is 5^p / 2^(s+1): c reads back iff |c 2^(s+1) - 2P| < 5^p,
 * or = 5^p when m is even (ties go to even). 1 yes, 0 no, -1 cannot tell
 * here (overflow, the short gap below a power of two, v >= 10^17). */
static int exact_reads_back(uint64_t c, uint64_t m, int e, int p)
{
    if (p < 0 || p > 32 || m == (1ull << 52)) return -1;
    int s = -(e + p);
    if (s <= 0 || s + 1 >= 64) return -1;
    u128 f5 = (u128)pow5_u64[p > 27 ? 27 : p];
    if (p > 27) f5 *= pow5_u64[p - 27];
    if (f5 >> 72) return -1; /* so that 2P < 2^54 * 2^72 fits */
    u128 big = (u128)m * f5 * 2;
    if ((u128)c >> (126 - (s + 1))) return -1; /* so that c 2^(s+1) < 2^126 */
    u128 lhs = (u128)c << (s + 1);
    u128 diff = lhs > big ? lhs - big : big - lhs;
    return diff < f5 || (diff == f5 && !(m & 1));
}

/* Does the decimal d * 10^(k - ndig + 1) read back as v? Exact when it can be
 * decided with one correctly rounded IEEE operation; -1 = cannot tell here. */
static int reads_back(uint64_t d, int ndig, int k, double v)
{
    int q = k - ndig + 1; /* value = d * 10^q */
    if (d > (1ull << 53) || q < -22 || q > 22) return -1;
    double x = q < 0 ? (double)d / pow10_exact[-q] : (double)d * pow10_exact[q];
    return x == v;
}

/* intensities_format_double into a buffer writable for SLACK bytes. */
static size_t format_into(double v, char *buf)
{
    if (!isfinite(v)) {
        memcpy(buf, "null", 5);
        return 4;
    }
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    bool neg = bits >> 63;
    unsigned bexp = (unsigned)(bits >> 52) & 0x7ff;
    uint64_t frac = bits & ((1ull << 52) - 1);
    if (bexp == 0 && frac == 0) {
        memcpy(buf, neg ? "-0" : "0", neg ? 3 : 2);
        return neg ? 2 : 1;
    }
    if (bexp == 0) return format_slow(v, buf); /* subnormal */
    uint64_t m = frac | (1ull << 52);
    int e = (int)bexp - 1075;
    double av = neg ? -v : v;

    /* k = floor(log10(av)): an estimate from the binary exponent, corrected
     * by the 17-digit result's own length. */
    int k = ((e + 52) * 78913) >> 18; /* floor((e + 52) log10 2), arithmetic shift */
    uint64_t d17 = 0;
    for (int tries = 0; tries < 3; tries++) {
        d17 = scaled(m, e, 16 - k);
        if (d17 == UINT64_MAX) return format_slow(v, buf);
        if (d17 >= pow10_u64[17]) k++;
        else if (d17 < pow10_u64[16]) k--;
        else break;
    }
    if (d17 < pow10_u64[16] || d17 >= pow10_u64[17]) return format_slow(v, buf);

    char digbuf[72], *dig; /* digits end at digbuf + 24; the rest is read-slack */
    char *dend = digbuf + 24;
    int n;
    for (int nd = 15; nd <= 16; nd++) {
        /* round(X / 10^(17 - nd)) from d17 = round(X): exact unless d17 sits on
         * the half-way point, where the double rounding could go wrong. */
        uint64_t div = nd == 15 ? 100 : 10, r = d17 % div, d = d17 / div;
        if (r == div / 2) d = scaled(m, e, nd - 1 - k);
        else if (r > div / 2) d++;
        if (d == UINT64_MAX) return format_slow(v, buf);
        /* d * div at the 17-digit scale 10^(16-k): check it exactly */
        int ok = exact_reads_back(d * div, m, e, 16 - k);
        int kk = k;
        if (d >= pow10_u64[nd]) { /* rounded up to 10^nd: one digit fewer, next decade */
            d /= 10;
            kk++;
        }
        if (ok < 0) ok = reads_back(d, nd, kk, av);
        if (ok < 0) {
            /* cannot decide exactly here: let strtod decide */
            char tmp[SLACK];
            dig = utoa_back(d, dend);
            n = (int)(dend - dig);
            while (n > 1 && dig[n - 1] == '0') n--;
            layout(dig, n, kk, false, tmp);
            ok = strtod(tmp, NULL) == av;
        }
        if (ok) {
            dig = utoa_back(d, dend);
            n = (int)(dend - dig);
            while (n > 1 && dig[n - 1] == '0') n--;
            return layout(dig, n, kk, neg, buf);
        }
    }
    dig = utoa_back(d17, dend);
    n = (int)(dend - dig);
    while (n > 1 && dig[n - 1] == '0') n--;
    return layout(dig, n, k, neg, buf);
}

size_t intensities_format_double(double v, char *buf)
{
    char tmp[SLACK + 8];
    size_t n = format_into(v, tmp);
    memcpy(buf, tmp, n + 1);
    return n;
}

/* ,"name":[[a,b,c],...] or [[...]] */
static int put_triples(struct body *b, const double (*t)[3], size_t n)
{
    if (body_append(b, "[", 1) != BODY_OK) return -1;
    for (size_t i = 0; i < n; i++) {
        char *p = body_reserve(b, 3 * INTENSITIES_DOUBLE_MAX + 8 + SLACK, NULL);
        if (!p) return -1;
        char *o = p;
        if (i) *o++ = ',';
        *o++ = '[';
        o += format_into(t[i][0], o);
        *o++ = ',';
        o += format_into(t[i][1], o);
        *o++ = ',';
        o += format_into(t[i][2], o);
        *o++ = ']';
        body_commit(b, (size_t)(o - p));
    }
    return body_append(b, "]", 1) == BODY_OK ? 0 : -1;
}

/* One piece of the output: triples [a, b) of one array, with the comma
 * before each triple but the array's first. */
struct piece {
    const double (*t)[3];
    size_t a, b;
    struct body out;
    int failed;
};

static void print_piece(struct piece *p)
{
    body_init(&p->out, SIZE_MAX - 1);
    p->failed = 0;
    if (p->a >= p->b) return;
    if (!body_reserve(&p->out, (p->b - p->a) * 60 + 64, NULL)) {
        p->failed = 1;
        return;
    }
    for (size_t i = p->a; i < p->b; i++) {
        char *q = body_reserve(&p->out, 3 * INTENSITIES_DOUBLE_MAX + 8 + SLACK, NULL);
        if (!q) {
            p->failed = 1;
            return;
        }
        char *o = q;
        if (i) *o++ = ',';
        *o++ = '[';
        o += format_into(p->t[i][0], o);
        *o++ = ',';
        o += format_into(p->t[i][1], o);
        *o++ = ',';
        o += format_into(p->t[i][2], o);
        *o++ = ']';
        body_commit(&p->out, (size_t)(o - q));
    }
}

struct worker {
    struct piece *pieces;
    size_t first, step, count;
};

static void *work(void *arg)
{
    struct worker *w = arg;
    for (size_t k = w->first; k < w->count; k += w->step) print_piece(&w->pieces[k]);
    return NULL;
}

#define MAX_PRINT_THREADS 16

char *intensities_to_json_mt(const double (*rgb)[3], size_t n, const struct phong_terms *terms,
                             unsigned nthreads, size_t *len)
{
    *len = 0;
    if (nthreads < 1 || n * (terms ? 5 : 1) < 200000) nthreads = 1;
    if (nthreads > MAX_PRINT_THREADS) nthreads = MAX_PRINT_THREADS;
    if (nthreads == 1) return intensities_to_json(rgb, n, terms, len);

    const double(*sets[5])[3] = {rgb};
    static const char *const keys[5] = {"{\"rgb\":[", ",\"terms\":{\"emission\":[",
                                        ",\"ambient\":[", ",\"diffuse\":[", ",\"specular\":["};
    size_t nsets = 1;
    if (terms) {
        sets[1] = (const double(*)[3])terms->emission;
        sets[2] = (const double(*)[3])terms->ambient;
        sets[3] = (const double(*)[3])terms->diffuse;
        sets[4] = (const double(*)[3])terms->specular;
        nsets = 5;
    }
    size_t npieces = nsets * nthreads;
    struct piece *pieces = mem_calloc(npieces, sizeof *pieces);
    if (!pieces) return NULL;
    for (size_t s = 0; s < nsets; s++)
        for (unsigned t = 0; t < nthreads; t++) {
            struct piece *p = &pieces[s * nthreads + t];
            p->t = sets[s] ? sets[s] : rgb;
            p->a = sets[s] ? n * t / nthreads : 0;
            p->b = sets[s] ? n * (t + 1) / nthreads : 0;
        }
    struct worker w[MAX_PRINT_THREADS];
    pthread_t tid[MAX_PRINT_THREADS];
    bool started[MAX_PRINT_THREADS] = {false};
    for (unsigned t = 0; t < nthreads; t++) w[t] = (struct worker){pieces, t, nthreads, npieces};
    for (unsigned t = 1; t < nthreads; t++)
        started[t] = pthread_create(&tid[t], NULL, work, &w[t]) == 0;
    work(&w[0]);
    for (unsigned t = 1; t < nthreads; t++) {
        if (started[t]) pthread_join(tid[t], NULL);
        else work(&w[t]); /* no thread: do its share here */
    }
    size_t total = 2, failed = 0;
    for (size_t k = 0; k < npieces; k++) {
        total += pieces[k].out.len;
        failed |= (size_t)pieces[k].failed;
    }
    for (size_t s = 0; s < nsets; s++) total += strlen(keys[s]) + 1;
    char *json = failed ? NULL : mem_alloc(total + 1);
    if (json) {
        char *o = json;
        for (size_t s = 0; s < nsets; s++) {
            size_t kl = strlen(keys[s]);
            memcpy(o, keys[s], kl);
            o += kl;
            for (unsigned t = 0; t < nthreads; t++) {
                struct piece *p = &pieces[s * nthreads + t];
                if (p->out.len) memcpy(o, p->out.data, p->out.len);
                o += p->out.len;
            }
            *o++ = ']';
        }
        if (terms) *o++ = '}';
        *o++ = '}';
        *o = '\0';
        *len = (size_t)(o - json);
    }
    for (size_t k = 0; k < npieces; k++) body_free(&pieces[k].out);
    mem_free(pieces);
    return json;
}

char *intensities_to_json(const double (*rgb)[3], size_t n, const struct phong_terms *terms,
                          size_t *len)
{
    struct body b;
    body_init(&b, SIZE_MAX - 1);
    /* one allocation up front, sized for typical numbers (about 18 characters
     * each): growing a 60 MB buffer by doubling would copy it several times */
    size_t nsets = terms ? 5 : 1;
    if (n < SIZE_MAX / 64 / nsets && !body_reserve(&b, 128 + n * 60 * nsets, NULL)) return NULL;
    int r = body_append(&b, "{\"rgb\":", 7) == BODY_OK ? 0 : -1;
    if (!r) r = put_triples(&b, rgb, n);
    if (!r && terms) {
        const char *names[4] = {"emission", "ambient", "diffuse", "specular"};
        double(*const sets[4])[3] = {terms->emission, terms->ambient, terms->diffuse,
                                     terms->specular};
        r = body_append(&b, ",\"terms\":{", 10) == BODY_OK ? 0 : -1;
        for (int s = 0; s < 4 && !r; s++) {
            char key[32];
            int kn = snprintf(key, sizeof key, "%s\"%s\":", s ? "," : "", names[s]);
            r = body_append(&b, key, (size_t)kn) == BODY_OK ? 0 : -1;
            if (!r) r = put_triples(&b, (const double(*)[3])sets[s], sets[s] ? n : 0);
        }
        if (!r) r = body_append(&b, "}", 1) == BODY_OK ? 0 : -1;
    }
    if (!r) r = body_append(&b, "}", 1) == BODY_OK ? 0 : -1;
    if (r) {
        body_free(&b);
        *len = 0;
        return NULL;
    }
    return body_take(&b, len);
}
