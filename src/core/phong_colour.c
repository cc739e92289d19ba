/* phong_colour.c -- the output transfer: the contract's sRGB curve and
 * quantisation (phong_srgb_encode, phong_quantize), the 8-bit threshold
 * tables that give the same codes by lookup, and the one definition of a
 * pixel's value from its samples (phong__finish_pixel). Shared by every
 * kernel; calls nothing else in the core.
 */
#include "phong.h"
#include "core/phong_colour.h"

#include <math.h>
#include <pthread.h>
#include <string.h>

/* ---- output transfer ---- */

double phong_srgb_encode(double v)
{
    if (!(v > 0)) return 0;
    if (v >= 1) return 1;
    if (v <= 0.0031308) return 12.92 * v;
    return 1.055 * pow(v, 1 / 2.4) - 0.055;
}

uint32_t phong_quantize(double v, unsigned bits)
{
    double m = bits == 16 ? 65535.0 : 255.0;
    if (!(v > 0)) return 0;
    if (v >= 1) return (uint32_t)m;
    /* The double p = v * m may round onto a tie that the exact product is
     * not (0.3 * 255 = 76.4999... rounds to 76.5): fma gives the exact error
     * e = v * m - p, and since p's fraction is a multiple of ulp(p) > 2|e|,
     * e only decides when the fraction is exactly one half. */
    double p = v * m;
    double e = fma(v, m, -p);
    double fl = floor(p);
    double fr = p - fl;
    uint32_t q = (uint32_t)fl;
    if (fr > 0.5 || (fr == 0.5 && e >= 0)) q++;
    return q;
}

/* ---- the image ---- */

void phong__out_init(const struct phong_scene *s, enum phong_output output, struct phong__out *o)
{
    const struct phong_image *im = &s->image;
    o->linear = output == PHONG_OUTPUT_LINEAR;
    /* linear output's codes are never written: its tables are not built */
    o->bits = o->linear ? 8 : im->bit_depth;
    o->srgb = im->encoding == PHONG_ENCODING_SRGB;
    o->alpha = im->alpha;
    o->ch = im->alpha ? 4 : 3;
    o->kk = im->samples * im->samples;
    o->t8 = o->lin8 = NULL;
    for (int c = 0; c < 3; c++) {
        o->bgl[c] = im->background[c];
        o->bgc[c] = fmin(1, fmax(0, im->background[c]));
        o->bgq[c] = 0;
    }
    if (o->linear) return;
    o->t8 = o->bits == 8 ? phong__enc8_table(o->srgb) : NULL;
    o->lin8 = phong__enc8_table(false);
    for (int c = 0; c < 3; c++) o->bgq[c] = phong__encode(o, o->bgc[c]);
}

size_t phong__pixel_bytes(const struct phong__out *o)
{
    return (size_t)o->ch * (o->linear ? sizeof(double) : o->bits / 8);
}

uint32_t phong__encode(const struct phong__out *o, double v)
{
    if (o->bits == 8) return phong__encode8(o->t8, v);
    return phong_quantize(o->srgb ? phong_srgb_encode(v) : v, o->bits);
}

/* ---- 8-bit output by threshold tables ----
 *
 * phong_quantize(v, 8) and phong_quantize(phong_srgb_encode(v), 8) are
 * non-decreasing step functions of the double v in [0, 1] with 256 steps: the
 * first exactly (round half up of the exact product v * 255), the second as
 * far as pow is monotonic (glibc's pow is correctly rounded in practice; the
 * unit test compares the table with the direct function on every threshold's
 * neighbourhood and on random values). Each table holds, for q = 1 ... 255,
 * the smallest double whose code is q, found by bisection on the ordered bit
 * patterns of the non-negative doubles with the direct function itself, so a
 * lookup gives exactly the direct function's code. A 4096-bucket index gives
 * the code at each bucket's start; the few thresholds inside a bucket are
 * then stepped over. Built once per process (pthread_once). */

static struct phong__enc8 enc8_tab[2];
/* each table is built on its first use (the sRGB one costs 255 bisections
 * of pow calls, once per process; a process that never writes sRGB never
 * pays for it) */
static pthread_once_t enc8_once[2] = {PTHREAD_ONCE_INIT, PTHREAD_ONCE_INIT};

static uint32_t enc8_direct(int srgb, double v)
{
    return phong_quantize(srgb ? phong_srgb_encode(v) : v, 8);
}

static double bits_to_double(uint64_t b)
{
    double d;
    memcpy(&d, &b, sizeof d);
    return d;
}

static uint64_t double_to_bits(double d)
{
    uint64_t b;
    memcpy(&b, &d, sizeof b);
    return b;
}

static void enc8_build(int t)
{
    struct phong__enc8 *e = &enc8_tab[t];
    e->thr[0] = -HUGE_VAL;
    const uint64_t one = double_to_bits(1.0);
    for (uint32_t q = 1; q <= 255; q++) {
        /* The smallest v in (0, 1] with code >= q (the code of 0 is 0, of 1
         * is 255), by bisection between lo and hi, code(lo) < q <= code(hi).
         * The bracket is grown around the step's place by the inverse
         * transfer, so that a process's first image pays a few calls of
         * the direct function per code, not one per bit of a double; the
         * bisection alone decides the answer. */
        double c = (q - 0.5) / 255;
        double guess = !t ? c : c <= 0.04045 ? c / 12.92 : pow((c + 0.055) / 1.055, 2.4);
        uint64_t g = double_to_bits(guess > 0 && guess < 1 ? guess : 0.5);
        uint64_t lo, hi, step = 4;
        if (enc8_direct(t, bits_to_double(g)) >= q) {
            hi = g;
            for (;;) {
                lo = hi > step ? hi - step : 0;
                if (lo == 0 || enc8_direct(t, bits_to_double(lo)) < q) break;
                hi = lo;
                step *= 2;
            }
        } else {
            lo = g;
            for (;;) {
                hi = one - lo > step ? lo + step : one;
                if (hi == one || enc8_direct(t, bits_to_double(hi)) >= q) break;
                lo = hi;
                step *= 2;
            }
        }
        while (hi - lo > 1) {
            uint64_t mid = lo + (hi - lo) / 2;
            if (enc8_direct(t, bits_to_double(mid)) >= q) hi = mid;
            else lo = mid;
        }
        e->thr[q] = bits_to_double(hi);
    }
    e->thr[256] = HUGE_VAL;
    /* the float thresholds: the smallest float >= thr[q] (the code of a
     * float f is the code of (double) f, non-decreasing) */
    e->fthr[0] = -HUGE_VALF;
    e->fthr[256] = HUGE_VALF;
    for (int q = 1; q <= 255; q++) {
        float f = (float)e->thr[q];
        if ((double)f < e->thr[q]) f = nextafterf(f, 2.0f);
        e->fthr[q] = f;
    }
    uint32_t q = 0;
    e->maxstep = 0;
    for (uint32_t b = 0; b <= PHONG__ENC8_BUCKETS; b++) {
        double v = (double)b / PHONG__ENC8_BUCKETS;
        while (v >= e->thr[q + 1]) q++;
        e->start[b] = (uint8_t)q;
        /* thresholds inside [v, v + 1 / BUCKETS) */
        double vn = (double)(b + 1) / PHONG__ENC8_BUCKETS;
        unsigned n = 0;
        while (q + 1 + n <= 255 && e->thr[q + 1 + n] < vn) n++;
        if (n > e->maxstep) e->maxstep = n;
    }
}

static void enc8_build_linear(void)
{
    enc8_build(0);
}

static void enc8_build_srgb(void)
{
    enc8_build(1);
}

const struct phong__enc8 *phong__enc8_table(bool srgb)
{
    if (srgb) pthread_once(&enc8_once[1], enc8_build_srgb);
    else pthread_once(&enc8_once[0], enc8_build_linear);
    return &enc8_tab[srgb ? 1 : 0];
}

void phong__put(const struct phong__out *o, void *row, uint32_t col, const uint32_t q[4])
{
    if (o->bits == 8) {
        uint8_t *p = (uint8_t *)row + (size_t)col * o->ch;
        for (unsigned c = 0; c < o->ch; c++) p[c] = (uint8_t)q[c];
    } else {
        uint16_t *p = (uint16_t *)row + (size_t)col * o->ch;
        for (unsigned c = 0; c < o->ch; c++) p[c] = (uint16_t)q[c];
    }
}

void phong__put_background(const struct phong__out *o, void *row, uint32_t col)
{
    if (o->linear) {
        /* the background as given; with alpha nothing at all (premultiplied) */
        double *p = (double *)row + (size_t)col * o->ch;
        for (int c = 0; c < 3; c++) p[c] = o->alpha ? 0 : o->bgl[c];
        if (o->alpha) p[3] = 0;
        return;
    }
    uint32_t q[4] = {o->bgq[0], o->bgq[1], o->bgq[2], 0};
    phong__put(o, row, col, q);
}

/* A linear pixel: the mean of its k x k samples' I, a miss counting as the
 * background, or (alpha) premultiplied, a miss counting 0. Sums of values
 * >= 0, so no cancellation; kk - nhit is exact. */
static void finish_linear(const struct phong__out *o, void *row, uint32_t col, const double sum[3],
                          unsigned nhit)
{
    if (nhit == 0) {
        phong__put_background(o, row, col);
        return;
    }
    double *p = (double *)row + (size_t)col * o->ch;
    double kk = (double)o->kk;
    for (int c = 0; c < 3; c++) {
        double miss = o->alpha ? 0 : (kk - nhit) * o->bgl[c];
        p[c] = (sum[c] + miss) / kk;
    }
    if (o->alpha) p[3] = nhit / kk;
}

/* Writes the pixel whose hit samples sum to sum[] (clamped colours, or I
 * for linear output) with nhit of kk samples hitting. */
void phong__finish_pixel(const struct phong__out *o, void *row, uint32_t col, const double sum[3],
                         unsigned nhit)
{
    if (o->linear) {
        finish_linear(o, row, col, sum, nhit);
        return;
    }
    uint32_t q[4];
    if (nhit == 0) {
        q[0] = o->bgq[0];
        q[1] = o->bgq[1];
        q[2] = o->bgq[2];
        q[3] = 0;
    } else {
        for (int c = 0; c < 3; c++) {
            double v;
            if (o->alpha) v = sum[c] / nhit; /* straight colour: the hitting samples' mean */
            else v = (sum[c] + (o->kk - nhit) * o->bgc[c]) / o->kk;
            q[c] = o->bits == 8 ? phong__encode8(o->t8, v) : phong__encode(o, v);
        }
        q[3] = o->bits == 8 ? phong__encode8(o->lin8, (double)nhit / o->kk)
                            : phong_quantize((double)nhit / o->kk, o->bits);
    }
    phong__put(o, row, col, q);
}
