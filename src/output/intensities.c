/* intensities.c -- the /v1/intensities JSON writer and its exact double printer.
 *
 * Printing every double with snprintf("%.17g") and checking each shorter
 * form with strtod costs far more than shading the point it belongs to, for
 * the three numbers of each of up to a million points. Every number is the
 * first of its correctly rounded 15, 16 and 17 significant digits that reads
 * back as itself, decided exactly:
 *
 *   - format_fast, for most doubles in [1e-11, 1e16) (all a shaded point
 *     gives but 0 and 1): v * 10^(16-k) = m * 5^p / 2^s in 64.64 fixed point
 *     from one 64x64-bit product, both shorter candidates rounded from it and
 *     tested against half an ulp in 128-bit integers, the digits made eight at
 *     a time;
 *   - format_general, for everything else (the code format_fast was derived
 *     from, and its reference in tests/unit/test_intensities.c): the same
 *     arithmetic step by step, Clinger's fast path or strtod where the
 *     integers would overflow, and snprintf + strtod for subnormals and
 *     huge values.
 */
#include "output/intensities.h"

#include <math.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "util/alloc.h"
#include "util/body.h"
#include "util/pool.h"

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

/* intensities_format_double into a buffer writable for SLACK bytes: the
 * general path, for every double. */
static size_t format_general(double v, char *buf)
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

/* ---- the fast path: most doubles in [1e-11, 1e16) ----------------------- */

/* The 8 decimal digits of v < 10^8, most significant first, as the bytes of
 * a little-endian word (digit values 0-9, not yet ASCII): v splits into two
 * 4-digit halves, each into two 2-digit quarters, each into two digits, all
 * lanes at once (x * 10486 >> 20 is x / 100 and x * 103 >> 10 is x / 10 for
 * the lane values that occur: below 10^4 and 10^2). */
static uint64_t digits8(uint32_t v)
{
    uint64_t x = (uint64_t)(v / 10000) | (uint64_t)(v % 10000) << 32;
    uint64_t hundreds = (x * 10486) >> 20 & 0x0000007F0000007Full;
    x = hundreds | (x - hundreds * 100) << 16;
    uint64_t tens = (x * 103) >> 10 & 0x000F000F000F000Full;
    return tens | (x - tens * 10) << 8;
}

#define ASCII_ZEROS 0x3030303030303030ull

/* pow10_up[j + 11]: the least double >= 10^j, -11 <= j <= 17, so that for a
 * double v, v >= 10^j exactly iff v >= pow10_up[j + 11]. */
static const double pow10_up[29] = {
    0x1.5fd7fe1796496p-37, 0x1.b7cdfd9d7bdbbp-34, 0x1.12e0be826d695p-30, 0x1.5798ee2308c3ap-27,
    0x1.ad7f29abcaf49p-24, 0x1.0c6f7a0b5ed8ep-20, 0x1.4f8b588e368f1p-17, 0x1.a36e2eb1c432dp-14,
    0x1.0624dd2f1a9fcp-10, 0x1.47ae147ae147bp-7,  0x1.999999999999ap-4,  0x1.0000000000000p+0,
    0x1.4000000000000p+3,  0x1.9000000000000p+6,  0x1.f400000000000p+9,  0x1.3880000000000p+13,
    0x1.86a0000000000p+16, 0x1.e848000000000p+19, 0x1.312d000000000p+23, 0x1.7d78400000000p+26,
    0x1.dcd6500000000p+29, 0x1.2a05f20000000p+33, 0x1.74876e8000000p+36, 0x1.d1a94a2000000p+39,
    0x1.2309ce5400000p+43, 0x1.6bcc41e900000p+46, 0x1.c6bf526340000p+49, 0x1.1c37937e08000p+53,
    0x1.6345785d8a000p+56};

/* X = v 10^(16-k) in 64.64 fixed point (F = X 2^64, exact: the fast path
 * has s <= 63 and X < 2^64). The candidate c (at X's scale) reads back as v
 * iff |c 2^64 - F| < H, H = half an ulp of v on that scale = 5^p 2^(63-s)
 * (= H: when m is even, ties to even) -- exact_reads_back's test, scaled by
 * 2^(63-s). m is not a power of two (there the gap below v is narrower). */
static bool reads_back_at(uint64_t c, u128 F, u128 H, uint64_t m)
{
    u128 lhs = (u128)c << 64;
    u128 diff = lhs > F ? lhs - F : F - lhs;
    return diff < H || (diff == H && !(m & 1));
}

/* Rounding X to fewer digits, when d17 = round(X) ends in 5 or 50 (then d17
 * is the half-way point between the candidates d and d + 1, and the
 * rounding of X to d17 cannot tell the side): does X round up, half to
 * even? */
static bool round_up_at_tie(uint64_t d17, u128 F, uint64_t d)
{
    u128 mid = (u128)d17 << 64;
    return F > mid || (F == mid && (d & 1));
}

/* What format_general writes, computed faster for the doubles that take no
 * detour there: v = m 2^e normal and not a power of two, X = v 10^(16-k)
 * = m 5^p / 2^s with 5^p in 64 bits and 1 <= s <= 63. The digits and the
 * read-back test are those of format_general, by the same exact arithmetic
 * (x computed once); where format_general would hand a number to
 * format_slow (whose layout is printf's), this returns 0 and
 * format_general decides. */
static size_t format_fast(double v, char *buf)
{
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    unsigned bexp = (unsigned)(bits >> 52) & 0x7ff;
    uint64_t frac = bits & ((1ull << 52) - 1);
    if (bexp == 0 || bexp == 0x7ff || frac == 0) return 0;
    bool neg = bits >> 63;
    uint64_t m = frac | (1ull << 52);
    int e = (int)bexp - 1075;
    /* floor((e + 52) log10 2) is k or k - 1; a comparison decides (without
     * a branch), so that d17 is computed once */
    int k = ((e + 52) * 78913) >> 18;
    if (k < -12 || k > 16) return 0;
    k += (neg ? -v : v) >= pow10_up[k + 12];
    u128 F = 0;
    int p = 0, s = 0;
    uint64_t d17 = 0;
    for (int tries = 0;; tries++) {
        p = 16 - k;
        if (tries == 3 || p < 0 || p > 27) return 0;
        s = -(e + p);
        if (s < 1 || s > 63) return 0;
        /* X < 10^18 (k is right within one), so F = m 5^p 2^(64-s) fits */
        F = ((u128)m * pow5_u64[p]) << (64 - s);
        uint64_t q = (uint64_t)(F >> 64), below = (uint64_t)F;
        d17 = q + (below > (1ull << 63) || (below == (1ull << 63) && (q & 1)));
        if (d17 >= pow10_u64[17]) k++; /* X rounded up to 10^17 */
        else if (d17 < pow10_u64[16]) k--;
        else break;
    }
    uint64_t r15 = d17 % 100, r16 = d17 % 10;
    if ((r15 == 50 && p < 2) || (r16 == 5 && p < 1))
        return 0; /* format_general's exact rounding fails there */
    /* both shorter candidates, both tested: cheaper than the mispredicted
     * branch of testing the second only when the first fails */
    uint64_t d15 = d17 / 100, d16 = d17 / 10;
    d15 += (r15 > 50) | ((r15 == 50) & round_up_at_tie(d17, F, d15));
    d16 += (r16 > 5) | ((r16 == 5) & round_up_at_tie(d17, F, d16));
    u128 H = (u128)pow5_u64[p] << (63 - s);
    bool ok15 = reads_back_at(d15 * 100, F, H, m);
    bool ok16 = reads_back_at(d16 * 10, F, H, m);
    uint64_t d = ok15 ? d15 : ok16 ? d16 : d17;
    int nd = ok15 ? 15 : ok16 ? 16 : 17;
    char digbuf[72]; /* the 17-digit form of d; layout reads (not uses) 48 bytes */
    int kk = k;
    if (d == pow10_u64[nd]) { /* rounded up into the next decade: "1" */
        d /= 10;
        kk++;
    }
    uint64_t rest = d % pow10_u64[16];
    uint64_t hi = digits8((uint32_t)(rest / 100000000u));
    uint64_t lo = digits8((uint32_t)(rest % 100000000u));
    digbuf[0] = (char)('0' + d / pow10_u64[16]);
    uint64_t hia = hi + ASCII_ZEROS, loa = lo + ASCII_ZEROS;
    memcpy(digbuf + 1, &hia, 8);
    memcpy(digbuf + 9, &loa, 8);
    /* trailing zeros: the zero digits at the top of the last non-zero word */
    int tz = lo ? __builtin_clzll(lo) / 8 : hi ? 8 + __builtin_clzll(hi) / 8 : 16;
    return layout(digbuf + 17 - nd, nd - tz, kk, neg, buf);
}

/* intensities_format_double into a buffer writable for SLACK bytes. */
static size_t format_into(double v, char *buf)
{
    if (v == 1) { /* the clamped colour channel, a third of a typical answer */
        memcpy(buf, "1", 2);
        return 1;
    }
    size_t n = format_fast(v, buf);
    return n ? n : format_general(v, buf);
}

size_t intensities_format_double(double v, char *buf)
{
    char tmp[SLACK + 8];
    size_t n = format_into(v, tmp);
    memcpy(buf, tmp, n + 1);
    return n;
}

/* ---- the JSON writer -------------------------------------------------- */

/* At most one comma, brackets and commas and three numbers a triple. */
#define TRIPLE_MAX (3 * INTENSITIES_DOUBLE_MAX + 5)
/* Past the end of a piece's room: the scratch of the last format_into. */
#define PIECE_SLACK (2 * SLACK)

static const char *const set_keys[INTENSITIES_MAX_SETS] = {
    "{\"rgb\":[", ",\"terms\":{\"emission\":[", ",\"ambient\":[", ",\"diffuse\":[",
    ",\"specular\":["};
#define KEY_MAX 24 /* the longest key above, and the closing "]}}" */

void intensities_doc_init(struct intensities_doc *d, const double (*rgb)[3], size_t n,
                          const struct phong_terms *terms, size_t per_piece)
{
    memset(d, 0, sizeof *d);
    d->n = n;
    d->sets[0] = rgb;
    d->nsets = 1;
    if (terms) {
        d->sets[1] = (const double(*)[3])terms->emission;
        d->sets[2] = (const double(*)[3])terms->ambient;
        d->sets[3] = (const double(*)[3])terms->diffuse;
        d->sets[4] = (const double(*)[3])terms->specular;
        d->nsets = INTENSITIES_MAX_SETS;
    }
    if (per_piece < 1) per_piece = 1;
    /* every set has at least one piece: its key and brackets */
    d->per_set = n / per_piece + (n % per_piece != 0);
    if (d->per_set < 1) d->per_set = 1;
}

size_t intensities_doc_pieces(const struct intensities_doc *d)
{
    return d->nsets * d->per_set;
}

/* Piece k's set and triples [*a, *b). */
static size_t piece_range(const struct intensities_doc *d, size_t k, size_t *a, size_t *b)
{
    size_t s = k / d->per_set, i = k % d->per_set;
    *a = d->sets[s] ? d->n / d->per_set * i + (i < d->n % d->per_set ? i : d->n % d->per_set) : 0;
    *b = d->sets[s] ? *a + d->n / d->per_set + (i < d->n % d->per_set) : 0;
    return s;
}

size_t intensities_piece_room(const struct intensities_doc *d, size_t k)
{
    size_t a, b;
    piece_range(d, k, &a, &b);
    return (b - a) * TRIPLE_MAX + KEY_MAX + PIECE_SLACK;
}

size_t intensities_piece_span(const struct intensities_doc *d, size_t k, size_t *a, size_t *b)
{
    return piece_range(d, k, a, b);
}

/* Piece k, triple j of its set at t[j - a] (t the piece's own triples). */
static size_t print_piece(const struct intensities_doc *d, size_t k, const double (*t)[3], char *out)
{
    size_t a, b, s = piece_range(d, k, &a, &b), i = k % d->per_set;
    char *o = out;
    if (i == 0) {
        size_t kl = strlen(set_keys[s]);
        memcpy(o, set_keys[s], kl);
        o += kl;
    }
    for (size_t j = a; j < b; j++) {
        if (j) *o++ = ',';
        *o++ = '[';
        o += format_into(t[j - a][0], o);
        *o++ = ',';
        o += format_into(t[j - a][1], o);
        *o++ = ',';
        o += format_into(t[j - a][2], o);
        *o++ = ']';
    }
    if (i + 1 == d->per_set) {
        *o++ = ']';
        if (s + 1 == d->nsets) {
            if (d->nsets > 1) *o++ = '}';
            *o++ = '}';
        }
    }
    return (size_t)(o - out);
}

size_t intensities_piece(const struct intensities_doc *d, size_t k, char *out)
{
    size_t a, b, s = piece_range(d, k, &a, &b);
    return print_piece(d, k, d->sets[s] ? d->sets[s] + a : NULL, out);
}

size_t intensities_piece_from(const struct intensities_doc *d, size_t k, const double (*vals)[3],
                              char *out)
{
    return print_piece(d, k, vals, out);
}

/* The whole body's pieces, each printed at the start of its own room (every
 * room in the one block), then moved down to its place: a memmove within
 * pages already touched, where growing a buffer or joining per-thread
 * buffers copied and faulted in everything again. Unused room at the end is
 * never touched, so costs no memory. */
struct print_all {
    const struct intensities_doc *d;
    char **at;   /* each piece's room */
    size_t *len; /* what it printed */
    const atomic_int *cancel;
};

static void print_task(void *arg, unsigned k)
{
    struct print_all *pa = arg;
    if (pa->cancel && atomic_load_explicit(pa->cancel, memory_order_relaxed)) return;
    pa->len[k] = intensities_piece(pa->d, k, pa->at[k]);
}

/* From this many triples over all sets on, the pieces go to the pool. */
#define PRINT_SPLIT_MIN 200000
#define PRINT_PIECE_TRIPLES 16384
#define PRINT_MAX_PIECES 1024

char *intensities_to_json_mt(const double (*rgb)[3], size_t n, const struct phong_terms *terms,
                             unsigned nthreads, struct pool *pool, const atomic_int *cancel,
                             size_t *len)
{
    *len = 0;
    size_t nsets = terms ? INTENSITIES_MAX_SETS : 1;
    if (n > (SIZE_MAX / 2 - 4096) / TRIPLE_MAX / nsets) return NULL;
    bool split = nthreads > 1 && pool && n * nsets >= PRINT_SPLIT_MIN;
    size_t per = split ? PRINT_PIECE_TRIPLES : n + 1;
    if (split && n / per > PRINT_MAX_PIECES / nsets) per = n / (PRINT_MAX_PIECES / nsets) + 1;
    struct intensities_doc d;
    intensities_doc_init(&d, rgb, n, terms, per);
    size_t np = intensities_doc_pieces(&d), room = 1;
    for (size_t k = 0; k < np; k++) room += intensities_piece_room(&d, k);
    char *json = mem_alloc(room);
    char **at = mem_alloc(np * sizeof *at);
    size_t *plen = mem_calloc(np, sizeof *plen);
    if (!json || !at || !plen) {
        mem_free(json);
        mem_free(at);
        mem_free(plen);
        return NULL;
    }
    body_advise_huge(json, room);
    char *o = json;
    for (size_t k = 0; k < np; k++) {
        at[k] = o;
        o += intensities_piece_room(&d, k);
    }
    struct print_all pa = {&d, at, plen, cancel};
    pool_for(split ? pool : NULL, (unsigned)np, nthreads, print_task, &pa);
    /* in order, each moved down to where the last one ended: never past its
     * own room's start, so never over a piece not yet moved */
    o = json;
    for (size_t k = 0; k < np; k++) {
        if (plen[k] && o != at[k]) memmove(o, at[k], plen[k]);
        o += plen[k];
    }
    *o = '\0';
    mem_free(at);
    mem_free(plen);
    if (cancel && atomic_load(cancel)) {
        mem_free(json);
        return NULL;
    }
    *len = (size_t)(o - json);
    return json;
}

char *intensities_to_json(const double (*rgb)[3], size_t n, const struct phong_terms *terms,
                          size_t *len)
{
    return intensities_to_json_mt(rgb, n, terms, 1, NULL, NULL, len);
}
