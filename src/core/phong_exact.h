/* phong_exact.h -- private to src/core/: the correctly rounded intensities
 * of one point (phong_exact.c). Not part of the API.
 *
 *   struct phong__exact *x = ...;        // caller's storage (large: lights)
 *   phong__exact_init(x, &scene);        // once per scene
 *   phong__exact_point(x, p, rgb, t);    // any number of points, any thread
 *   phong__exact_point4(x, p4, rgb4, t4); // or four at a time
 *
 * Every number written is the exact value of the contract's formulas (on the
 * scene's and the point's doubles) rounded once to the nearest double, ties
 * to even: rgb clamped to [0, 1], the terms unclamped, a term beyond
 * DBL_MAX written as DBL_MAX. The decisions the contract lets take either
 * side within 1e-14 (ndl > 0 for a light with specular, the spot cone,
 * Blinn-Phong's L + V = 0, the inside test) are taken with thresholds moved
 * by 1e-14 towards the side taken on them (phong_exact_eval.inc); where a
 * decision (E = P, d = 0 too) cannot be told from its threshold at the
 * largest precision (PHONG__EXACT_PREC_MAX bits), the point is taken as
 * lying on it. The values are the correctly rounded ones of the side taken.
 *
 * How (Ziv's strategy): a first evaluation that carries, beside every
 * value, a proven bound on its distance to the exact value (a running
 * error analysis, phong_exact.c); a value whose whole interval rounds to
 * one double is done. The first try is in pairs of doubles with FMA (about
 * 106 bits) where the CPU has FMA and the scene's exponents are integral,
 * else (or where its range check, the SSE underflow and overflow flags,
 * discards it) in x87 long double; phong__exact_point4 runs the
 * double-double try on four points at once (AVX2). The other values are evaluated
 * again in pairs of long doubles (about 128 bits), then with MPFR at 128,
 * 256, ... bits, with the same analysis, until each rounds to one double.
 * An exact value (emission, a product of doubles, a sum of such) comes out
 * of MPFR with a bound of 0, so exact midpoints end with ties to even. */
#ifndef PHONGD_PHONG_EXACT_H
#define PHONGD_PHONG_EXACT_H

#include "phong.h"

/* lights prepared per scene (the contract's default light limit); more are
 * prepared per point */
#define PHONG__EXACT_MAXL 64

/* The Ziv loop's precisions: 128 bits, doubled up to this. */
#define PHONG__EXACT_PREC_MAX 8192

/* the long double evaluation's per-light constants: a value and its bound */
struct phong__xn {
    long double v, e;
};
struct phong__xlight {
    const struct phong_light *src;
    struct phong__xn L[3], pos[3], S[3], cosc, kc, kl, kq;
    struct phong__xn kla[3], kld[3], kls[3];
    bool spec, has_a, has_d, active;
};

/* the same in long double pairs (h + l, the second try) */
struct phong__xxn {
    long double h, l, e;
};
struct phong__xxlight {
    const struct phong_light *src;
    struct phong__xxn L[3], pos[3], S[3], cosc, kc, kl, kq;
    struct phong__xxn kla[3], kld[3], kls[3];
    bool spec, has_a, has_d, active;
};
struct phong__xxscene {
    struct phong__xxn r, Ep[3], w[3], Vinf[3], ambsum[3];
    int eye_inside;
    bool persp, localv, blinn;
    double shin;
};

/* the same in pairs of doubles (h + l and a bound, the first try) */
struct phong__ddn {
    double h, l, e;
};
struct phong__ddlight {
    const struct phong_light *src;
    struct phong__ddn L[3], pos[3], S[3], cosc, kc, kl, kq;
    struct phong__ddn kla[3], kld[3], kls[3];
    bool spec, has_a, has_d, active;
};
struct phong__ddscene {
    struct phong__ddn r, Ep[3], w[3], Vinf[3], ambsum[3];
    int eye_inside;
    bool persp, localv, blinn;
    double shin;
};

struct phong__exact {
    const struct phong_scene *s;
    /* the double-double try runs (x86-64 with FMA, at most
     * PHONG__EXACT_MAXL lights, integral exponents) */
    bool dd_ok;
    /* ... and four points at once (AVX2, and a decided eye_inside) */
    bool v_ok;
    struct phong__ddscene ds;
    struct phong__ddlight dlt[PHONG__EXACT_MAXL];
    struct phong__xxscene xs;
    struct phong__xxlight xlt[PHONG__EXACT_MAXL];
    struct phong__xn r, Ep[3], w[3], Vinf[3], ambsum[3];
    int eye_inside; /* +1 inside, -1 outside, 0 undecided (perspective only) */
    bool persp, localv, blinn;
    double shin;
    /* long double really rounds to 64 bits (x87 does; an emulator such as
     * valgrind's rounds to 53): else the two long double tries are skipped,
     * as their bounds and splits assume 64 */
    bool ld_ok;
    size_t nl; /* lights prepared in lt (the first PHONG__EXACT_MAXL) */
    struct phong__xlight lt[PHONG__EXACT_MAXL];
};

/* Prepares x for the points of s (s must outlive x). */
void phong__exact_init(struct phong__exact *x, const struct phong_scene *s);

/* The point p's rgb and, if t is not NULL, its terms t[0..3][c] (emission,
 * ambient, diffuse, specular). Thread-safe (MPFR's caches are per thread).
 * The return value says which try decided the last value: 0 the first one
 * (double-double or long double), 1 the long double pairs, else the
 * highest MPFR precision used. */
unsigned phong__exact_point(const struct phong__exact *x, const double p[3], double rgb[3],
                            double t[4][3]);

/* The same for the four points p[0..3] (rgb[0..3], t[0..3] or NULL): on
 * AVX2 the double-double try runs on the four at once, and a point it
 * leaves goes through phong__exact_point. The same numbers as four calls
 * of phong__exact_point (each is the correctly rounded one). */
void phong__exact_point4(const struct phong__exact *x, const double (*p)[3], double (*rgb)[3],
                         double (*t)[4][3]);

/* For tests and benchmarks: whether the first try for p was the
 * double-double one and decided every value (rgb, and the terms if terms):
 * 1 it did, 0 it ran and left some, -1 it did not run (not x->dd_ok) or
 * the flags sent p to the long double try. */
int phong__exact_dd(const struct phong__exact *x, const double p[3], int terms);
/* The same for the four-point try on p[0..3]: the lanes (bit i for p[i])
 * whose every value it rounded, or -1 when it does not run (not x->v_ok)
 * or its flags sent the four to phong__exact_point. */
int phong__exact_v(const struct phong__exact *x, const double (*p)[3], int terms);
/* For tests: the double-double tries' rounding tests on the interval
 * h + l +- e (clamp: an rgb value): 1 and *d when the one-point test
 * (dd_round) decides it, 0 when it does not, -1 without the try; the
 * four-point quick test on four such intervals: the lanes it decides
 * (d[i] for them), the others left to dd_round, -1 without AVX2. */
int phong__exact_round_dd(double h, double l, double e, int clamp, double *d);
int phong__exact_round_v(const double h[4], const double l[4], const double e[4], int clamp, double d[4]);

#endif
