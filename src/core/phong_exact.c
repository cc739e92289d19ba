/* phong_exact.c -- see phong_exact.h: the correctly rounded intensities of
 * one point, by Ziv's strategy over a running error analysis.
 *
 * THE ANALYSIS. Every quantity is a value v and a bound e with
 * |exact - v| <= e, where exact is the value of the same formula on exact
 * reals (the formulas are phong_exact_eval.inc's, written once for the three
 * arithmetics below). Each operation propagates its operands' bounds by
 * rules that are exact, not first-order, and adds its own rounding:
 *
 *   a + b   e = ea + eb + rnd
 *   a * b   e = |a| eb + |b| ea + ea eb + rnd
 *   a / b   e = (ea + |a / b| eb) / (|b| - eb) + rnd    (needs |b| > 2 eb)
 *   sqrt a  e = ea / sqrt(a) + rnd                      (a > 2 ea; else
 *                                                        sqrt(max(a, 0) + ea));
 *           the long double try takes 0.5859 ea / sqrt(a) (ld_sqrt says why)
 *   a . b   e = sum(|a_i| eb_i + |b_i| ea_i + ea_i eb_i) + 3 u sum |a_i b_i|
 *           (the long double try: u (sum |p_i| + |p_0 + p_1| + |v|), its
 *           steps' roundings one by one)
 *   x ^ n   e = x^n (D + D^2) + rnd, D = n ex / (x - ex) (|log x| moves by
 *           at most ex / (x - ex), and e^D - 1 <= D + D^2 for D <= 1)
 *   cos a   e = ea + rnd                                (cos is 1-Lipschitz)
 *
 * where rnd is the operation's own rounding: u |v| for a result rounded to
 * nearest with unit roundoff u (2^-64 in x87's long double; 64 u^2 = 2^-122
 * for the pairs of long doubles, whose algorithms' proven bounds are at most
 * 15 u^2, and 2^-100 for the pairs of doubles, the first try where the CPU
 * has FMA, its section below; 2^-p in MPFR at p bits, and 0 when MPFR
 * reports the result exact). Negation,
 * halving and copying are exact; max(0, x) and min(1, x) keep the bound
 * (both are 1-Lipschitz, and the exact N.L is at most 1).
 *
 * The bounds are themselves computed in long double (the double-double
 * try's in double: its section says how that is covered), rounded to nearest, so
 * each may come out low by 2^-64 a step. In the long double and pair
 * arithmetics every bound is a sum of products of non-negative terms (the
 * denominators |b| - eb and sqrt(a) are kept at least half their first
 * term), so after k steps it is low by at most a factor (1 - 2^-64)^k: the
 * rounding test multiplies it by 1 + 2^-48, which covers k up to 2^15,
 * beyond what a point with the most lights takes. No product or quotient of
 * the scene's doubles leaves long double's normal range (the smallest is
 * above 1e-2600, the range ends at 1e-4931), so underflow adds nothing there
 * but in the powers, which carry LDBL_MIN for it. The MPFR path multiplies
 * each bound by INFL = 1 + 2^-56 after every step instead, and adds ETA, as
 * its values can be far smaller than a double.
 *
 * The long double powers x^n use binary powering for integral n up to
 * 65536 (each product by the rules) and glibc's log1pl and expl beyond;
 * their bound trusts each to 2^-61 relative (LD_LIBM: 8 units of the last
 * place; glibc's own tables of measured errors, libm-test-ulps, give at
 * most 2 or 3 for x86-64's long double exp and log1p). This is the one
 * assumption outside the rules above. The pairs compute integral powers by
 * binary powering and leave other powers to MPFR, whose functions are
 * correctly rounded (its documented guarantee). The cosine of a cutoff is
 * MPFR's, once per scene.
 *
 * ROUNDING. A value is done when every real within its bound rounds to the
 * same double (round_pair): rounding is monotone, so the exact value rounds
 * to it too. The exact values are never negative, and rgb is clamped to
 * [0, 1] first (the clamp is monotone as well).
 */
#include "core/phong_exact.h"

#include <float.h>
#include <math.h>
#include <mpfr.h>
#include <stdint.h>
#include <string.h>

#define INFL (1 + 0x1p-56L)
#define ETA (4 * LDBL_TRUE_MIN)
#define LD_U (LDBL_EPSILON / 2)
#define LD_LIBM 0x1p-61L
#define LD_INF ((long double)INFINITY)

/* a double beyond the range is written as DBL_MAX (JSON has no infinity) */
static inline double finite_or_max(double d) { return d > DBL_MAX ? DBL_MAX : d; }

/* ---- the long double arithmetic ---- */

typedef struct phong__xn ldn;
struct ld_ctx {
    int undec, cap;
};

static inline long double ld_r(long double v) { return fabsl(v) * LD_U; }

static inline void ld_set_d(struct ld_ctx *C, ldn *o, double d)
{
    (void)C;
    o->v = (long double)d;
    o->e = 0;
}
static inline void ld_set(struct ld_ctx *C, ldn *o, const ldn *a)
{
    (void)C;
    *o = *a;
}
static inline void ld_add(struct ld_ctx *C, ldn *o, const ldn *a, const ldn *b)
{
    (void)C;
    long double v = a->v + b->v;
    o->e = a->e + b->e + ld_r(v);
    o->v = v;
}
static inline void ld_sub(struct ld_ctx *C, ldn *o, const ldn *a, const ldn *b)
{
    (void)C;
    long double v = a->v - b->v;
    o->e = a->e + b->e + ld_r(v);
    o->v = v;
}
/* x - y as ld_sub for two doubles x, y (a point's p - C), but no rounding charged where
 * TwoSum's error term says the difference was exact (x - y = v + t
 * exactly, rounding to nearest without overflow), as two doubles'
 * difference in 64 bits usually is; asked only there, as the test costs a
 * few operations */
static inline void ld_sub_dd(struct ld_ctx *C, ldn *o, const ldn *a, const ldn *b)
{
    (void)C;
    long double x = a->v, y = -b->v, v = x + y;
    long double yy = v - x, t = (x - (v - yy)) + (y - yy);
    o->e = a->e + b->e + (t == 0 ? 0 : ld_r(v));
    o->v = v;
}
static inline void ld_mul(struct ld_ctx *C, ldn *o, const ldn *a, const ldn *b)
{
    (void)C;
    long double v = a->v * b->v;
    o->e = fabsl(a->v) * b->e + fabsl(b->v) * a->e + a->e * b->e + ld_r(v);
    o->v = v;
}
/* needs |b| > 2 eb, so that the bound's own roundings stay relative */
static inline void ld_div(struct ld_ctx *C, ldn *o, const ldn *a, const ldn *b)
{
    (void)C;
    long double bv = fabsl(b->v);
    if (!(bv > 2 * b->e)) {
        o->v = 0;
        o->e = LD_INF;
        return;
    }
    long double q = a->v / b->v;
    o->e = (a->e + fabsl(q) * b->e) / (bv - b->e) + ld_r(q);
    o->v = q;
}
static inline void ld_sqrt(struct ld_ctx *C, ldn *o, const ldn *a)
{
    (void)C;
    if (a->v > 2 * a->e) {
        /* |sqrt(A) - sqrt(a)| = |A - a| / (sqrt(A) + sqrt(a)), and A > a / 2:
         * at most ea / ((1 + sqrt(1/2)) sqrt(a)) = 0.585786... ea / sqrt(a),
         * and sqrt(a) >= s / (1 + u): 0.5859 covers both */
        long double s = sqrtl(a->v);
        o->e = a->e * 0.5859L / s + ld_r(s);
        o->v = s;
    } else {
        long double m = a->v > 0 ? a->v : 0;
        long double e = a->e == 0 ? 0 : sqrtl(m + a->e);
        o->v = sqrtl(m);
        o->e = e;
    }
}
static inline void ld_neg(ldn *o, const ldn *a)
{
    o->v = -a->v;
    o->e = a->e;
}
static inline void ld_half(struct ld_ctx *C, ldn *o, const ldn *a)
{
    (void)C;
    o->v = a->v * 0.5L;
    o->e = a->e * 0.5L;
}
static inline void ld_max0(struct ld_ctx *C, ldn *o, const ldn *a)
{
    (void)C;
    if (a->v >= a->e) {
        *o = *a;
    } else if (-a->v >= a->e) {
        o->v = o->e = 0;
    } else {
        long double hi = a->v + a->e;
        o->v = hi * 0.5L;
        o->e = hi * 0.5L;
    }
}
static inline void ld_min1(struct ld_ctx *C, ldn *o, const ldn *a)
{
    (void)C;
    o->e = a->e;
    o->v = a->v > 1 ? 1 : a->v;
}
static inline int ld_sign(const ldn *a) { return a->v > a->e ? 1 : -a->v > a->e ? -1 : 0; }
static inline int ld_zero(const ldn *a) { return a->v == 0 && a->e == 0; }
/* a . b as (p0 + p1) + p2: the rounding is that of each step, u |p_i| for
 * the products, u |s1| and u |v| for the two sums (at most 3 u sum |p_i|,
 * gamma_3, and less where the terms cancel) */
static inline void ld_dot(struct ld_ctx *C, ldn *o, const ldn a[3], const ldn b[3])
{
    (void)C;
    long double p0 = a[0].v * b[0].v, p1 = a[1].v * b[1].v, p2 = a[2].v * b[2].v;
    long double s1 = p0 + p1, v = s1 + p2;
    long double e = fabsl(a[0].v) * b[0].e + fabsl(b[0].v) * a[0].e + a[0].e * b[0].e +
                    fabsl(a[1].v) * b[1].e + fabsl(b[1].v) * a[1].e + a[1].e * b[1].e +
                    fabsl(a[2].v) * b[2].e + fabsl(b[2].v) * a[2].e + a[2].e * b[2].e +
                    LD_U * (fabsl(p0) + fabsl(p1) + fabsl(p2) + fabsl(s1) + fabsl(v));
    o->v = v;
    o->e = e;
}
/* out = x / |x| as x * (1 / |x|), len = |x|; the same contract as G(norm) */
static inline int ld_norm(struct ld_ctx *C, ldn out[3], ldn *len, const ldn x[3])
{
    ld_dot(C, len, x, x);
    ld_sqrt(C, len, len);
    if (ld_zero(len)) {
        for (int c = 0; c < 3; c++)
            out[c].v = out[c].e = 0;
        return 0;
    }
    ldn one = {1, 0}, il;
    ld_div(C, &il, &one, len);
    for (int c = 0; c < 3; c++)
        ld_mul(C, &out[c], &x[c], &il);
    return ld_sign(len) > 0 ? 1 : -1;
}

/* (1 - omx)^n for omx >= 0 (exactly), with x^0 = 1 and max(0, 1 - omx) */
static void ld_pow1m(struct ld_ctx *C, ldn *o, const ldn *omx, double n)
{
    if (n == 0) {
        ld_set_d(C, o, 1);
        return;
    }
    /* certainly omx >= 1, so s = max(0, 1 - omx) = 0: v - 1 is exact near 1
     * and within 2^-64 of itself beyond, hence the margin */
    if (omx->v - 1 >= omx->e * INFL + fabsl(omx->v) * 0x1p-63L) {
        o->v = o->e = 0;
        return;
    }
    if (omx->v + omx->e >= 1) {
        /* s in [0, s_hi], s_hi = 1 - (omx - e) <= 2 e: the power in [0, s_hi^n] */
        long double sh = (1 - omx->v + omx->e) * INFL;
        long double b = sh >= 1  ? 1
                        : n >= 1 ? sh
                                 : powl(sh, (long double)n) * (1 + LD_LIBM) * INFL + LDBL_MIN;
        o->v = b * 0.5L;
        o->e = b * 0.5L * INFL;
        return;
    }
    if (n == 1) {
        ldn one = {1, 0};
        ld_sub(C, o, &one, omx);
        return;
    }
    if (n == floor(n) && n <= 65536 && omx->v + omx->e < 1) {
        /* binary powering of x = 1 - omx (certainly > 0 here), each product
         * by the rules, as the pairs do: no libm. Below 2^-16000 the power
         * is flushed to 0 with its value (doubled) as the bound (the
         * remaining factors' exact values are at most 1). */
        ldn one = {1, 0}, x1, a;
        ld_sub(C, &x1, &one, omx);
        uint32_t k = (uint32_t)n;
        int top = 31;
        while (!(k >> top & 1u))
            top--;
        a = x1;
        for (int bit = top - 1; bit >= 0; bit--) {
            ld_mul(C, &a, &a, &a);
            if (k >> bit & 1u) ld_mul(C, &a, &a, &x1);
            if (a.v < 0x1p-16000L) {
                o->v = 0;
                o->e = 2 * (fabsl(a.v) + a.e) * INFL;
                return;
            }
        }
        *o = a;
        return;
    }
    /* exp(n log1p(-omx)): log1p(-x) moves by at most e / (1 - (omx + e)) */
    long double hi = (omx->v + omx->e) * INFL;
    if (!(1 - hi > 0)) { /* omx not certainly below 1 after all */
        o->v = 0;
        o->e = LD_INF;
        return;
    }
    long double t = log1pl(-omx->v);
    long double dt = (omx->e / (1 - hi) * INFL + LD_LIBM * fabsl(t)) * INFL;
    long double y = (long double)n * t;
    long double dy = ((long double)n * dt * INFL + ld_r(y)) * INFL;
    if (!(dy <= 0.5L)) {
        o->v = 0;
        o->e = LD_INF;
        return;
    }
    long double f = expl(y);
    o->v = f;
    o->e = (f * (dy + dy * dy + LD_LIBM) / (1 - LD_LIBM) * INFL + LDBL_MIN) * INFL;
}

/* cos(deg degrees), by MPFR at 128 bits: the argument deg pi / 180 (at most
 * pi) is off by at most 3 2^-128 of itself, the cosine adds 2^-128; then the
 * rounding to long double */
static void ld_cosdeg(struct ld_ctx *C, ldn *o, double deg)
{
    (void)C;
    mpfr_t a, pi;
    mpfr_inits2(128, a, pi, (mpfr_ptr)0);
    mpfr_const_pi(pi, MPFR_RNDN);
    mpfr_mul_d(a, pi, deg, MPFR_RNDN);
    mpfr_div_ui(a, a, 180, MPFR_RNDN);
    mpfr_cos(a, a, MPFR_RNDN);
    o->v = mpfr_get_ld(a, MPFR_RNDN);
    o->e = (ld_r(o->v) + 0x1p-120L) * INFL;
    mpfr_clears(a, pi, (mpfr_ptr)0);
}

#define NUM ldn
#define CTX struct ld_ctx
#define LIGHT struct phong__xlight
#define SCENE struct phong__exact
#define G(name) ld_##name
#define INIT(C, x) ((void)0)
#define CLEAR(x) ((void)0)
#define OWN_VEC 1
#include "core/phong_exact_eval.inc"
#undef NUM
#undef CTX
#undef LIGHT
#undef SCENE
#undef G
#undef INIT
#undef CLEAR
#undef OWN_VEC

/* ---- the long double pairs: h + l, about 128 bits, the same analysis ----
 *
 * The second try, before MPFR: a value is an unevaluated sum h + l of two
 * long doubles (|l| <= half an ulp of h), built from the error-free
 * transformations TwoSum, Fast2Sum and Dekker's TwoProduct (split by
 * 2^32 + 1 for 64-bit significands), which hold for any binary format
 * rounding to nearest without overflow or underflow (long double's range
 * has room for every value here). The algorithms are those of Joldes,
 * Muller and Popescu, "Tight and rigorous error bounds for basic building
 * blocks of double-word arithmetic" (ACM TOMS 2017): AccurateDWPlusDW
 * (3u^2 + 13u^3), DWTimesDW1 (7u^2), DWDivDW2 (15u^2 + 56u^3), and the
 * square root SQRTDWtoDW (25/8 u^2), u = 2^-64; each is charged XX_U =
 * 64 u^2 of its result. */

typedef struct phong__xxn xxn;
struct xx_ctx {
    int undec, cap;
};
#define XX_U 0x1p-122L
#define XX_SPLIT 4294967297.0L

static inline void two_sum(long double a, long double b, long double *s, long double *t)
{
    long double x = a + b, bb = x - a;
    *t = (a - (x - bb)) + (b - bb);
    *s = x;
}
static inline void fast_two_sum(long double a, long double b, long double *s, long double *t)
{
    long double x = a + b;
    *t = b - (x - a);
    *s = x;
}
static inline void two_prod(long double a, long double b, long double *p, long double *t)
{
    long double x = a * b;
    long double ca = XX_SPLIT * a, ah = ca - (ca - a), al = a - ah;
    long double cb = XX_SPLIT * b, bh = cb - (cb - b), bl = b - bh;
    *t = ((ah * bh - x) + ah * bl + al * bh) + al * bl;
    *p = x;
}
/* |x| of a pair, for the bounds (the final inflation covers l) */
static inline long double xx_abs(const xxn *a) { return fabsl(a->h); }
static inline long double xx_r(long double h) { return fabsl(h) * XX_U; }

static inline void xx_set_d(struct xx_ctx *C, xxn *o, double d)
{
    (void)C;
    o->h = (long double)d;
    o->l = 0;
    o->e = 0;
}
static inline void xx_set(struct xx_ctx *C, xxn *o, const xxn *a)
{
    (void)C;
    *o = *a;
}
static inline void xx_addv(long double xh, long double xl, long double yh, long double yl,
                           long double *zh, long double *zl)
{
    long double sh, sl, th, tl;
    two_sum(xh, yh, &sh, &sl);
    two_sum(xl, yl, &th, &tl);
    sl += th;
    fast_two_sum(sh, sl, &sh, &sl);
    sl += tl;
    fast_two_sum(sh, sl, zh, zl);
}
static inline void xx_add(struct xx_ctx *C, xxn *o, const xxn *a, const xxn *b)
{
    (void)C;
    long double e = a->e + b->e;
    xx_addv(a->h, a->l, b->h, b->l, &o->h, &o->l);
    o->e = e + xx_r(o->h);
}
static inline void xx_sub(struct xx_ctx *C, xxn *o, const xxn *a, const xxn *b)
{
    (void)C;
    long double e = a->e + b->e;
    xx_addv(a->h, a->l, -b->h, -b->l, &o->h, &o->l);
    o->e = e + xx_r(o->h);
}
static inline void xx_mulv(long double xh, long double xl, long double yh, long double yl,
                           long double *zh, long double *zl)
{
    long double ch, cl1;
    two_prod(xh, yh, &ch, &cl1);
    long double tl = xh * yl + xl * yh;
    long double cl = cl1 + tl;
    fast_two_sum(ch, cl, zh, zl);
}
static inline void xx_sub_dd(struct xx_ctx *C, xxn *o, const xxn *a, const xxn *b)
{
    xx_sub(C, o, a, b);
}
static inline void xx_mul(struct xx_ctx *C, xxn *o, const xxn *a, const xxn *b)
{
    (void)C;
    long double e = xx_abs(a) * b->e + xx_abs(b) * a->e + a->e * b->e;
    xx_mulv(a->h, a->l, b->h, b->l, &o->h, &o->l);
    o->e = e + xx_r(o->h);
}
static inline void xx_div(struct xx_ctx *C, xxn *o, const xxn *a, const xxn *b)
{
    (void)C;
    long double bv = xx_abs(b);
    if (!(bv > 2 * b->e) || b->h == 0) {
        o->h = o->l = 0;
        o->e = LD_INF;
        return;
    }
    long double ea = a->e, eb = b->e;
    /* DWDivDW2 */
    long double th = a->h / b->h;
    long double ch, cl1, cl2, cl3, cl4, rh, rl;
    two_prod(b->h, th, &ch, &cl1);
    cl2 = b->l * th;
    fast_two_sum(ch, cl2, &ch, &cl3);
    cl4 = cl1 + cl3;
    fast_two_sum(ch, cl4, &rh, &rl);
    long double ph, pl;
    two_sum(a->h, -rh, &ph, &pl);
    long double dh = pl - rl, dl = dh + a->l, d = ph + dl;
    long double tl = d / b->h;
    fast_two_sum(th, tl, &o->h, &o->l);
    o->e = (ea + xx_abs(o) * eb) / (bv - eb) + xx_r(o->h);
}
static inline void xx_sqrt(struct xx_ctx *C, xxn *o, const xxn *a)
{
    (void)C;
    long double ea = a->e;
    if (a->h > 2 * ea && a->h > 0) {
        long double s = sqrtl(a->h), p, pe;
        two_prod(s, s, &p, &pe);
        long double r = ((a->h - p) - pe + a->l) / (2 * s);
        fast_two_sum(s, r, &o->h, &o->l);
        o->e = ea / fabsl(o->h) + xx_r(o->h);
    } else {
        long double m = a->h > 0 ? a->h + fabsl(a->l) : 0;
        o->h = sqrtl(m);
        o->l = 0;
        /* both the exact root and o->h lie in [0, sqrt(m + ea)] */
        o->e = ea == 0 && a->l == 0 ? 0 : sqrtl(m + ea) * INFL;
    }
}
static inline void xx_neg(xxn *o, const xxn *a)
{
    o->h = -a->h;
    o->l = -a->l;
    o->e = a->e;
}
static inline void xx_half(struct xx_ctx *C, xxn *o, const xxn *a)
{
    (void)C;
    o->h = a->h * 0.5L;
    o->l = a->l * 0.5L;
    o->e = a->e * 0.5L;
}
/* +1 / -1 when the exact value's sign is certain (|l| is below 2^-63 |h|) */
static inline int xx_sign(const xxn *a)
{
    long double m = a->e + 2 * fabsl(a->l);
    return a->h > m ? 1 : -a->h > m ? -1 : 0;
}
static inline int xx_zero(const xxn *a) { return a->h == 0 && a->l == 0 && a->e == 0; }
static inline void xx_max0(struct xx_ctx *C, xxn *o, const xxn *a)
{
    (void)C;
    int s = xx_sign(a);
    if (s > 0 || xx_zero(a)) {
        *o = *a;
    } else if (s < 0) {
        o->h = o->l = o->e = 0;
    } else {
        long double hi = (a->h + fabsl(a->l) * 2 + a->e) * INFL;
        hi = hi > 0 ? hi : 0;
        o->h = hi * 0.5L;
        o->l = 0;
        o->e = hi * 0.5L * INFL;
    }
}
static inline void xx_min1(struct xx_ctx *C, xxn *o, const xxn *a)
{
    (void)C;
    *o = *a;
    if (a->h > 1 || (a->h == 1 && a->l > 0)) {
        o->h = 1;
        o->l = 0;
    }
}
static void xx_pow1m(struct xx_ctx *C, xxn *o, const xxn *omx, double n)
{
    if (n == 0) {
        xx_set_d(C, o, 1);
        return;
    }
    xxn one = {1, 0, 0}, x;
    xx_sub(C, &x, &one, omx);
    int s = xx_sign(&x);
    if (s < 0 || xx_zero(&x)) { /* certainly max(0, 1 - omx) = 0 */
        o->h = o->l = o->e = 0;
        return;
    }
    if (s == 0) {
        /* s in [0, s_hi]: the power in [0, s_hi^n] */
        long double sh = (x.h + 2 * fabsl(x.l) + x.e) * INFL;
        long double b = sh >= 1  ? 1
                        : n >= 1 ? sh
                                 : powl(sh, (long double)n) * (1 + LD_LIBM) * INFL + LDBL_MIN;
        o->h = b * 0.5L;
        o->l = 0;
        o->e = b * 0.5L * INFL;
        return;
    }
    if (!(n == floor(n) && n <= 4294967295.0)) { /* no pair log and exp: MPFR's */
        o->h = o->l = 0;
        o->e = LD_INF;
        return;
    }
    /* binary powering, each product by the rules; below 2^-16000 the power
     * is flushed to 0 with its value added to the bound (the remaining
     * factors are at most 1 + e: the bound is doubled for them) */
    uint32_t k = (uint32_t)n;
    int top = 31;
    while (!(k >> top & 1u))
        top--;
    xxn a = x;
    for (int bit = top - 1; bit >= 0; bit--) {
        xx_mul(C, &a, &a, &a);
        if (k >> bit & 1u) xx_mul(C, &a, &a, &x);
        if (a.h < 0x1p-16000L) {
            o->h = o->l = 0;
            o->e = 2 * (fabsl(a.h) + fabsl(a.l) + a.e) * INFL;
            return;
        }
    }
    *o = a;
}
/* cos(deg degrees) by MPFR at 192 bits (off by far less than 2^-180), as a
 * pair */
static void xx_cosdeg(struct xx_ctx *C, xxn *o, double deg)
{
    (void)C;
    mpfr_t a, pi;
    mpfr_inits2(192, a, pi, (mpfr_ptr)0);
    mpfr_const_pi(pi, MPFR_RNDN);
    mpfr_mul_d(a, pi, deg, MPFR_RNDN);
    mpfr_div_ui(a, a, 180, MPFR_RNDN);
    mpfr_cos(a, a, MPFR_RNDN);
    o->h = mpfr_get_ld(a, MPFR_RNDN);
    mpfr_sub_d(a, a, 0, MPFR_RNDN);
    {
        mpfr_t h;
        mpfr_init2(h, 192);
        mpfr_set_ld(h, o->h, MPFR_RNDN);
        mpfr_sub(a, a, h, MPFR_RNDN);
        mpfr_clear(h);
    }
    o->l = mpfr_get_ld(a, MPFR_RNDN);
    o->e = fabsl(o->l) * 0x1p-60L + 0x1p-180L;
    mpfr_clears(a, pi, (mpfr_ptr)0);
}

#define NUM xxn
#define CTX struct xx_ctx
#define LIGHT struct phong__xxlight
#define SCENE struct phong__xxscene
#define G(name) xx_##name
#define INIT(C, x) ((void)0)
#define CLEAR(x) ((void)0)
#define OWN_VEC 0
#include "core/phong_exact_eval.inc"
#undef NUM
#undef CTX
#undef LIGHT
#undef SCENE
#undef G
#undef INIT
#undef CLEAR
#undef OWN_VEC

/* 1 and *d when every real within e of h + l (clamped to [0, 1] if clamp;
 * the exact values here are never negative) rounds to the double d: d is
 * h rounded, and the exact value must lie strictly between the midpoints
 * of d and its neighbours (each exact in long double: two neighbouring
 * doubles have 54 significant bits together). h - m and m - h are exact
 * (Sterbenz: m is within a factor 2 of h); the sums with l and the
 * comparisons get 2^-62 of their size as margin, and e is inflated by
 * 2^-48 for its own roundings (2^-64 a step, a few thousand steps at
 * most). */
/* the neighbours of a finite double d >= 0 (the one below 0 is not asked for) */
static inline double next_up(double d)
{
    uint64_t b;
    memcpy(&b, &d, sizeof b);
    b++;
    memcpy(&d, &b, sizeof d);
    return d;
}
static inline double next_down(double d)
{
    uint64_t b;
    memcpy(&b, &d, sizeof b);
    b--;
    memcpy(&d, &b, sizeof d);
    return d;
}

static int round_pair(long double h, long double l, long double e, int clamp, double *out)
{
    if (!(e < LD_INF) || !isfinite(h) || !isfinite(l)) return 0;
    e = e * (1 + 0x1p-48L) + ETA;
    /* the quick test: both ends of a wider interval round alike (the
     * interval around h + l, widened by the roundings of h + l and of its
     * sums with -/+ e; l counts: in the double-double try it is up to half
     * a double's ulp, far beyond the margin) */
    long double m = e + (fabsl(h) + fabsl(l)) * 0x1p-62L;
    {
        long double c = h + l, lo = c - m, hi = c + m;
        lo = lo > 0 ? lo : 0;
        hi = hi > 0 ? hi : 0;
        if (clamp) {
            lo = lo < 1 ? lo : 1;
            hi = hi < 1 ? hi : 1;
        }
        double dl = finite_or_max((double)lo), dh = finite_or_max((double)hi);
        if (dl == dh) {
            *out = dl;
            return 1;
        }
    }
    if (clamp && h - 1 + l > m) { /* certainly above 1 */
        *out = 1;
        return 1;
    }
    if (h + l < -m) { /* certainly below 0 (a clamped value: 0) */
        if (!clamp) return 0;
        *out = 0;
        return 1;
    }
    double d0 = (double)h;
    if (clamp && d0 > 1) d0 = 1;
    if (d0 < 0) d0 = 0;
    d0 = finite_or_max(d0);
    /* h + l rounds to d0 or (h a midpoint, l tipping it) to a neighbour */
    double cand[3] = {d0, d0 > 0 ? next_down(d0) : d0, d0 < DBL_MAX ? next_up(d0) : d0};
    /* from here on, h - mlo and mhi - h are exact: only e and the rounding
     * of the sums with l count */
    m = e;
    for (int i = 0; i < 3; i++) {
        double d = cand[i];
        if (clamp && d > 1) continue;
        if (d != 0) {
            long double mlo = ((long double)d + (long double)next_down(d)) / 2;
            long double below = (h - mlo) + l;
            if (!(below > m + fabsl(below) * 0x1p-62L)) continue;
        }
        if (!(clamp && d == 1) && d != DBL_MAX) {
            long double mhi = ((long double)d + (long double)next_up(d)) / 2;
            long double above = (mhi - h) - l;
            if (!(above > m + fabsl(above) * 0x1p-62L)) continue;
        }
        *out = d;
        return 1;
    }
    return 0;
}

static int xx_round(const xxn *a, int clamp, double *d)
{
    return round_pair(a->h, a->l, a->e, clamp, d);
}

/* ---- double-double with FMA: the first try, where the CPU has FMA ----
 *
 * A value is an unevaluated sum h + l of two doubles (|l| <= half an ulp
 * of h) and a bound e in double. The algorithms are those of the pairs
 * above with the FMA's exact product error (TwoProdFMA: a b - RN(a b) =
 * fma(a, b, -RN(a b)) exactly) in place of Dekker's split: Joldes, Muller
 * and Popescu's AccurateDWPlusDW (3u^2 + 13u^3), DWTimesDW3 and DWDivDW2
 * (15u^2 + 56u^3), and the square root SQRTDWtoDW of Lefevre, Louvet,
 * Muller, Picot and Rideau (ACM TOMS 2023; 25/8 u^2), u = 2^-53; each is
 * charged DD_U = 64 u^2 = 2^-100 of its result, at least four times each
 * published bound. Sums of two doubles (p - C) are TwoSum's, exact.
 *
 * Range. Those bounds and the exactness of TwoSum and TwoProdFMA hold when
 * nothing overflows and no result is both below the normal range and
 * inexact; double's range is far narrower than long double's, so instead
 * of proving where every quantity lies, the try reads the SSE status flags
 * (dd_try): a point during whose try an overflow or an underflow (x86
 * raises it exactly for a tiny inexact result, with the exception masked)
 * was flagged is left to the long double try. The powers are flushed to 0
 * below 2^-400, their value moved into the bound, before they could
 * underflow. IEEE defaults are assumed as everywhere here: round to
 * nearest, no flush-to-zero or denormals-are-zero (never -ffast-math).
 *
 * Bounds computed in double come out low by at most 2^-53 a step (and
 * 2^-53 for each |h| standing for |h + l|); with at most PHONG__EXACT_MAXL
 * lights a point takes far fewer than 2^15 steps, so the rounding test's
 * factor 1 + 2^-35 covers them. Powers are integral only (binary powering,
 * each product by the rules): a scene with another shininess or spot
 * exponent does not take this try (dd_ok). */

#if defined(__x86_64__) && defined(__GNUC__)
#define PHONG__DD 1
#include <immintrin.h>
#if defined(__clang__)
#pragma clang attribute push(__attribute__((target("fma"))), apply_to = function)
#else
#pragma GCC push_options
#pragma GCC target("fma")
#endif

typedef struct phong__ddn ddn;
struct dd_ctx {
    int undec, cap;
    int tiny; /* a power was flushed to 0: the long double try may still round it */
};
#define DD_U 0x1p-100
#define DD_INF ((double)INFINITY)

static inline void d_two_sum(double a, double b, double *s, double *t)
{
    double x = a + b, bb = x - a;
    *t = (a - (x - bb)) + (b - bb);
    *s = x;
}
static inline void d_fast_two_sum(double a, double b, double *s, double *t)
{
    double x = a + b;
    *t = b - (x - a);
    *s = x;
}
static inline void d_two_prod(double a, double b, double *p, double *t)
{
    double x = a * b;
    *t = fma(a, b, -x);
    *p = x;
}
static inline double dd_r(double h) { return fabs(h) * DD_U; }

static inline void dd_set_d(struct dd_ctx *C, ddn *o, double d)
{
    (void)C;
    o->h = d;
    o->l = 0;
    o->e = 0;
}
static inline void dd_set(struct dd_ctx *C, ddn *o, const ddn *a)
{
    (void)C;
    *o = *a;
}
/* AccurateDWPlusDW */
static inline void dd_addv(double xh, double xl, double yh, double yl, double *zh, double *zl)
{
    double sh, sl, th, tl;
    d_two_sum(xh, yh, &sh, &sl);
    d_two_sum(xl, yl, &th, &tl);
    sl += th;
    d_fast_two_sum(sh, sl, &sh, &sl);
    sl += tl;
    d_fast_two_sum(sh, sl, zh, zl);
}
static inline void dd_add(struct dd_ctx *C, ddn *o, const ddn *a, const ddn *b)
{
    (void)C;
    double e = a->e + b->e;
    dd_addv(a->h, a->l, b->h, b->l, &o->h, &o->l);
    o->e = e + dd_r(o->h);
}
static inline void dd_sub(struct dd_ctx *C, ddn *o, const ddn *a, const ddn *b)
{
    (void)C;
    double e = a->e + b->e;
    dd_addv(a->h, a->l, -b->h, -b->l, &o->h, &o->l);
    o->e = e + dd_r(o->h);
}
/* x - y for two doubles (a point's p - C): TwoSum's h + l is exact */
static inline void dd_sub_dd(struct dd_ctx *C, ddn *o, const ddn *a, const ddn *b)
{
    (void)C;
    double e = a->e + b->e;
    d_two_sum(a->h, -b->h, &o->h, &o->l);
    o->e = e;
}
/* DWTimesDW3 */
static inline void dd_mulv(double xh, double xl, double yh, double yl, double *zh, double *zl)
{
    double ch, cl1;
    d_two_prod(xh, yh, &ch, &cl1);
    double tl0 = xl * yl;
    double tl1 = fma(xh, yl, tl0);
    double cl2 = fma(xl, yh, tl1);
    double cl3 = cl1 + cl2;
    d_fast_two_sum(ch, cl3, zh, zl);
}
static inline void dd_mul(struct dd_ctx *C, ddn *o, const ddn *a, const ddn *b)
{
    (void)C;
    double e = fabs(a->h) * b->e + fabs(b->h) * a->e + a->e * b->e;
    dd_mulv(a->h, a->l, b->h, b->l, &o->h, &o->l);
    o->e = e + dd_r(o->h);
}
/* DWDivDW2; needs |b| > 2 eb, as the others */
static inline void dd_div(struct dd_ctx *C, ddn *o, const ddn *a, const ddn *b)
{
    (void)C;
    double bv = fabs(b->h);
    if (!(bv > 2 * b->e) || b->h == 0) {
        o->h = o->l = 0;
        o->e = DD_INF;
        return;
    }
    double ea = a->e, eb = b->e;
    double th = a->h / b->h;
    double ch, cl1, cl2, cl3, cl4, rh, rl;
    d_two_prod(b->h, th, &ch, &cl1);
    cl2 = b->l * th;
    d_fast_two_sum(ch, cl2, &ch, &cl3);
    cl4 = cl1 + cl3;
    d_fast_two_sum(ch, cl4, &rh, &rl);
    double ph, pl;
    d_two_sum(a->h, -rh, &ph, &pl);
    double dh = pl - rl, dl = dh + a->l, d = ph + dl;
    double tl = d / b->h;
    d_fast_two_sum(th, tl, &o->h, &o->l);
    o->e = (ea + fabs(o->h) * eb) / (bv - eb) + dd_r(o->h);
}
/* SQRTDWtoDW; the propagated part as ld_sqrt's (0.5859 ea / sqrt(a)) */
static inline void dd_sqrt(struct dd_ctx *C, ddn *o, const ddn *a)
{
    (void)C;
    double ea = a->e;
    if (a->h > 2 * ea && a->h > 0) {
        double s = sqrt(a->h);
        double r1 = fma(-s, s, a->h), r2 = a->l + r1;
        double sl = r2 / (2 * s);
        d_fast_two_sum(s, sl, &o->h, &o->l);
        o->e = ea * 0.5859 / s + dd_r(o->h);
    } else {
        double m = a->h > 0 ? a->h + fabs(a->l) : 0;
        o->h = sqrt(m);
        o->l = 0;
        /* both the exact root and o->h lie in [0, sqrt(m + ea)] */
        o->e = ea == 0 && a->l == 0 ? 0 : sqrt(m + ea) * (1 + 0x1p-50);
    }
}
static inline void dd_neg(ddn *o, const ddn *a)
{
    o->h = -a->h;
    o->l = -a->l;
    o->e = a->e;
}
/* exact but below the normal range, where the flags see it */
static inline void dd_half(struct dd_ctx *C, ddn *o, const ddn *a)
{
    (void)C;
    o->h = a->h * 0.5;
    o->l = a->l * 0.5;
    o->e = a->e * 0.5;
}
static inline int dd_sign(const ddn *a)
{
    double m = a->e + 2 * fabs(a->l);
    return a->h > m ? 1 : -a->h > m ? -1 : 0;
}
static inline int dd_zero(const ddn *a) { return a->h == 0 && a->l == 0 && a->e == 0; }
static inline void dd_max0(struct dd_ctx *C, ddn *o, const ddn *a)
{
    (void)C;
    int s = dd_sign(a);
    if (s > 0 || dd_zero(a)) {
        *o = *a;
    } else if (s < 0) {
        o->h = o->l = o->e = 0;
    } else {
        double hi = (a->h + fabs(a->l) * 2 + a->e) * (1 + 0x1p-50);
        hi = hi > 0 ? hi : 0;
        o->h = hi * 0.5;
        o->l = 0;
        o->e = hi * 0.5 * (1 + 0x1p-50);
    }
}
static inline void dd_min1(struct dd_ctx *C, ddn *o, const ddn *a)
{
    (void)C;
    *o = *a;
    if (a->h > 1 || (a->h == 1 && a->l > 0)) {
        o->h = 1;
        o->l = 0;
    }
}
/* the power n of x = 1 - omx (omx >= 0 exactly), n integral (dd_ok) */
static void dd_pow1m(struct dd_ctx *C, ddn *o, const ddn *omx, double n)
{
    if (n == 0) {
        dd_set_d(C, o, 1);
        return;
    }
    if (!(n == floor(n) && n <= 4294967295.0)) { /* not taken: dd_ok */
        o->h = o->l = 0;
        o->e = DD_INF;
        return;
    }
    ddn one = {1, 0, 0}, x;
    dd_sub(C, &x, &one, omx);
    int s = dd_sign(&x);
    if (s < 0 || dd_zero(&x)) { /* certainly max(0, 1 - omx) = 0 */
        o->h = o->l = o->e = 0;
        return;
    }
    /* s in [0, s_hi] (uncertain sign), or x below 2^-400: the power (n >=
     * 1, the exact x at most 1) in [0, s_hi] */
    if (s == 0 || x.h < 0x1p-400) {
        C->tiny = x.h != 0;
        double sh = (fabs(x.h) + 2 * fabs(x.l) + x.e) * (1 + 0x1p-50);
        double b = sh >= 1 ? 1 : sh;
        o->h = b * 0.5;
        o->l = 0;
        o->e = b * 0.5 * (1 + 0x1p-50);
        return;
    }
    /* binary powering, each product by the rules; below 2^-400 with steps
     * left the power is flushed to 0 with its value (doubled) as the bound
     * (the remaining factors' exact values are at most 1), and C->tiny
     * lets the long double try, whose range goes on, have the values this
     * try leaves */
    uint32_t k = (uint32_t)n;
    int top = 31;
    while (!(k >> top & 1u))
        top--;
    ddn a = x;
    for (int bit = top - 1; bit >= 0; bit--) {
        dd_mul(C, &a, &a, &a);
        if (k >> bit & 1u) dd_mul(C, &a, &a, &x);
        if (a.h < 0x1p-400 && bit > 0) {
            o->h = o->l = 0;
            o->e = 2 * (fabs(a.h) + fabs(a.l) + a.e) * (1 + 0x1p-50);
            C->tiny = 1;
            return;
        }
    }
    *o = a;
}
/* cos(deg degrees) by MPFR at 192 bits (off by far less than 2^-180), as
 * a pair of doubles: l rounded once (2^-53 of it) */
static void dd_cosdeg(struct dd_ctx *C, ddn *o, double deg)
{
    (void)C;
    mpfr_t a, pi;
    mpfr_inits2(192, a, pi, (mpfr_ptr)0);
    mpfr_const_pi(pi, MPFR_RNDN);
    mpfr_mul_d(a, pi, deg, MPFR_RNDN);
    mpfr_div_ui(a, a, 180, MPFR_RNDN);
    mpfr_cos(a, a, MPFR_RNDN);
    o->h = mpfr_get_d(a, MPFR_RNDN);
    mpfr_sub_d(a, a, o->h, MPFR_RNDN); /* exact: a and h agree in their leading bits */
    o->l = mpfr_get_d(a, MPFR_RNDN);
    o->e = fabs(o->l) * 0x1p-52 + 0x1p-180;
    mpfr_clears(a, pi, (mpfr_ptr)0);
}

/* a . b as ((a0 b0 + a1 b1) + a2 b2), each step by the rules */
static inline void dd_dot(struct dd_ctx *C, ddn *o, const ddn a[3], const ddn b[3])
{
    ddn t;
    dd_mul(C, o, &a[0], &b[0]);
    dd_mul(C, &t, &a[1], &b[1]);
    dd_add(C, o, o, &t);
    dd_mul(C, &t, &a[2], &b[2]);
    dd_add(C, o, o, &t);
}
/* out = x / |x| as x * (1 / |x|), len = |x|: one division, not three; the
 * same contract as G(norm) */
static inline int dd_norm(struct dd_ctx *C, ddn out[3], ddn *len, const ddn x[3])
{
    dd_dot(C, len, x, x);
    dd_sqrt(C, len, len);
    if (dd_zero(len)) {
        for (int c = 0; c < 3; c++)
            out[c].h = out[c].l = out[c].e = 0;
        return 0;
    }
    ddn one = {1, 0, 0}, il;
    dd_div(C, &il, &one, len);
    for (int c = 0; c < 3; c++)
        dd_mul(C, &out[c], &x[c], &il);
    return dd_sign(len) > 0 ? 1 : -1;
}

#define NUM ddn
#define CTX struct dd_ctx
#define LIGHT struct phong__ddlight
#define SCENE struct phong__ddscene
#define G(name) dd_##name
#define INIT(C, x) ((void)0)
#define CLEAR(x) ((void)0)
#define OWN_VEC 1
#include "core/phong_exact_eval.inc"
#undef NUM
#undef CTX
#undef LIGHT
#undef SCENE
#undef G
#undef INIT
#undef CLEAR
#undef OWN_VEC

/* the SSE status flags of overflow and underflow (MXCSR's OE and UE), and
 * the modes flush-to-zero and denormals-are-zero (FZ, DAZ): with either set
 * (never by phongd; a library could) the tries are not taken */
#define DD_FLAGS 0x18u
#define DD_MODES 0x8040u
#if defined(__clang__)
#define DD_NOIPA __attribute__((noinline))
#else
#define DD_NOIPA __attribute__((noipa))
#endif

/* the point's values by double-double; a call of its own, so that none of
 * its operations moves past the reads of the flags around it (dd_try) */
DD_NOIPA static void dd_eval(const struct phong__exact *x, const double p[3], ddn out[5][3], int *undec,
                             int *tiny)
{
    struct dd_ctx C = {0, 0, 0};
    dd_point(&C, x->s, &x->ds, x->dlt, x->nl, p, out);
    *undec = C.undec;
    *tiny = C.tiny;
}

/* dd_eval's values and 1, or 0 when the flags show an overflow or an
 * underflow during it (the values are then not to be used) */
static int dd_try(const struct phong__exact *x, const double p[3], ddn out[5][3], int *undec, int *tiny)
{
    unsigned csr = _mm_getcsr();
    if (csr & DD_MODES) return 0;
    _mm_setcsr(csr & ~DD_FLAGS);
    __asm__ volatile("" ::: "memory");
    dd_eval(x, p, out, undec, tiny);
    __asm__ volatile("" ::: "memory");
    return !(_mm_getcsr() & DD_FLAGS);
}

/* 1 if the SSE flags see an underflow and an overflow as the tries need
 * (an emulator such as valgrind may not keep them: the tries are then not
 * taken). volatile: the probe must run on the machine. */
static bool dd_flags_work(void)
{
    unsigned csr = _mm_getcsr();
    if (csr & DD_MODES) return true; /* the tries step aside per point anyway */
    volatile double a = 0x1.0000000000001p-1000, b = 0x1p-60, big = 0x1p1000, r;
    _mm_setcsr(csr & ~DD_FLAGS);
    r = a * b; /* below the normal range and inexact */
    bool uf = (_mm_getcsr() & 0x10u) != 0;
    _mm_setcsr(csr & ~DD_FLAGS);
    r = big * big;
    bool of = (_mm_getcsr() & 0x08u) != 0;
    (void)r;
    _mm_setcsr(csr);
    return uf && of;
}

static void dd_init(struct phong__exact *x, const struct phong_scene *s)
{
    struct dd_ctx C = {0, 0, 0};
    dd_scene_prep(&C, s, &x->ds);
    for (size_t i = 0; i < x->nl; i++)
        if (s->lights[i].type != PHONG_LIGHT_AMBIENT) dd_light_prep(&C, s, &s->lights[i], &x->dlt[i]);
}
#if defined(__clang__)
#pragma clang attribute pop
#else
#pragma GCC pop_options
#endif

/* Every real within e (times 1 + 2^-35, the bound's own roundings) of h + l
 * rounds to h when |l| + e is below half the smaller gap from h to its
 * neighbours (h - next_down(h), exact); h in (0, 1) for rgb keeps the clamp
 * out of it. Else round_pair decides. */
static int dd_round(const ddn *a, int clamp, double *d)
{
    double e = a->e * (1 + 0x1p-35), h = a->h, l = a->l;
    if (!(e < DD_INF) || !isfinite(h) || !isfinite(l)) return 0;
    if (h == 0 && l == 0 && e == 0) { /* exactly 0 */
        *d = 0;
        return 1;
    }
    if (h > 0 && h <= DBL_MAX && (!clamp || h < 1)) {
        double gap = h - next_down(h);
        if ((fabs(l) + e) * (1 + 0x1p-50) < gap * 0.5) {
            *d = h;
            return 1;
        }
    }
    return round_pair((long double)h, (long double)l, (long double)e, clamp, d);
}

/* ---- the double-double try on four points at once (AVX2) ----
 *
 * The same arithmetic lane by lane (the operations above, each on four
 * independent points: the same algorithms, so the same rules and bounds),
 * which hides the latency of their chains of dependent additions. The
 * formulas are those of phong_exact_eval.inc with every branch turned into
 * a choice per lane: both sides are computed where a light may be cut off
 * for some points (out of the cone, behind the surface), and a lane keeps
 * an accumulator unchanged where its point takes no contribution, so each
 * lane's values and bounds come from the same operations as the one-point
 * try, but for the powers: one below 2^-400 is scaled instead of flushed
 * (v_pow1m, v_light_at). A lane whose decision the bound cannot tell (the
 * one-point try would take the threshold's side and mark it undecided) or
 * whose scaled power is neither formable nor negligible goes on through
 * the later tries (exact_rest); one any of whose values does not round
 * goes on from the values it did round. The whole group is shaded again
 * point by point when the flags show an underflow or an overflow (the
 * inputs of a lane whose side does not use them are replaced by 0 or 1
 * first, so that they raise none). */

#if defined(__clang__)
#pragma clang attribute push(__attribute__((target("avx2,fma"))), apply_to = function)
#else
#pragma GCC push_options
#pragma GCC target("avx2,fma")
#endif

typedef double v4 __attribute__((vector_size(32)));
typedef long long v4m __attribute__((vector_size(32))); /* a lane mask: all ones or 0 */
typedef struct {
    v4 h, l, e;
} vn;

static inline v4 v4_set(double d) { return (v4){d, d, d, d}; }
static inline v4 v_fma(v4 a, v4 b, v4 c) { return _mm256_fmadd_pd(a, b, c); }
static inline v4 v_abs(v4 a) { return (v4)((v4m)a & (v4m){0x7fffffffffffffffll, 0x7fffffffffffffffll, 0x7fffffffffffffffll, 0x7fffffffffffffffll}); }
static inline v4 v_sel(v4m m, v4 a, v4 b) { return (v4)(((v4m)a & m) | ((v4m)b & ~m)); }
static inline vn vn_sel(v4m m, vn a, vn b) { return (vn){v_sel(m, a.h, b.h), v_sel(m, a.l, b.l), v_sel(m, a.e, b.e)}; }
static inline vn vn_d(double d) { return (vn){v4_set(d), v4_set(0), v4_set(0)}; }
static inline vn vn_b(const ddn *a) { return (vn){v4_set(a->h), v4_set(a->l), v4_set(a->e)}; }
static inline bool v_any(v4m m) { return !_mm256_testz_si256((__m256i)m, (__m256i)m); }

static inline void v_two_sum(v4 a, v4 b, v4 *s, v4 *t)
{
    v4 x = a + b, bb = x - a;
    *t = (a - (x - bb)) + (b - bb);
    *s = x;
}
static inline void v_fast_two_sum(v4 a, v4 b, v4 *s, v4 *t)
{
    v4 x = a + b;
    *t = b - (x - a);
    *s = x;
}
static inline v4 v_r(v4 h) { return v_abs(h) * DD_U; }
static inline vn v_add(vn a, vn b)
{
    vn o;
    v4 sh, sl, th, tl;
    v_two_sum(a.h, b.h, &sh, &sl);
    v_two_sum(a.l, b.l, &th, &tl);
    sl += th;
    v_fast_two_sum(sh, sl, &sh, &sl);
    sl += tl;
    v_fast_two_sum(sh, sl, &o.h, &o.l);
    o.e = (a.e + b.e) + v_r(o.h);
    return o;
}
static inline vn v_neg(vn a) { return (vn){-a.h, -a.l, a.e}; }
static inline vn v_sub(vn a, vn b) { return v_add(a, v_neg(b)); }
static inline vn v_mul(vn a, vn b)
{
    vn o;
    v4 e = v_abs(a.h) * b.e + v_abs(b.h) * a.e + a.e * b.e;
    v4 ch = a.h * b.h, cl1 = v_fma(a.h, b.h, -ch);
    v4 tl0 = a.l * b.l;
    v4 tl1 = v_fma(a.h, b.l, tl0);
    v4 cl2 = v_fma(a.l, b.h, tl1);
    v4 cl3 = cl1 + cl2;
    v_fast_two_sum(ch, cl3, &o.h, &o.l);
    o.e = e + v_r(o.h);
    return o;
}
/* dd_div lane by lane; a lane with |b| <= 2 eb (or b = 0) gets the bound
 * inf, its divisor replaced by 1 first */
static inline vn v_div(vn a, vn b)
{
    v4 bv = v_abs(b.h);
    v4m ok = (bv > 2 * b.e) & (b.h != 0);
    v4 bh = v_sel(ok, b.h, v4_set(1)), bl = v_sel(ok, b.l, v4_set(0));
    v4 th = a.h / bh;
    v4 ch = bh * th, cl1 = v_fma(bh, th, -ch), cl2 = bl * th, cl3, cl4, rh, rl;
    v_fast_two_sum(ch, cl2, &ch, &cl3);
    cl4 = cl1 + cl3;
    v_fast_two_sum(ch, cl4, &rh, &rl);
    v4 ph, pl;
    v_two_sum(a.h, -rh, &ph, &pl);
    v4 dh = pl - rl, dl = dh + a.l, d = ph + dl;
    v4 tl = d / bh;
    vn o;
    v_fast_two_sum(th, tl, &o.h, &o.l);
    v4 den = v_sel(ok, bv - b.e, v4_set(1));
    o.e = (a.e + v_abs(o.h) * b.e) / den + v_r(o.h);
    vn bad = {v4_set(0), v4_set(0), v4_set(DD_INF)};
    return vn_sel(ok, o, bad);
}
static inline vn v_sqrt(vn a)
{
    v4m big = (a.h > 2 * a.e) & (a.h > 0);
    /* the first branch on a lane's value where it is taken, else on 1 */
    v4 h1 = v_sel(big, a.h, v4_set(1)), l1 = v_sel(big, a.l, v4_set(0));
    v4 s = _mm256_sqrt_pd(h1);
    v4 r1 = v_fma(-s, s, h1), r2 = l1 + r1;
    v4 sl = r2 / (2 * s);
    vn o1;
    v_fast_two_sum(s, sl, &o1.h, &o1.l);
    o1.e = a.e * 0.5859 / s + v_r(o1.h);
    v4 m = v_sel(a.h > 0, a.h + v_abs(a.l), v4_set(0));
    vn o2;
    o2.h = _mm256_sqrt_pd(m);
    o2.l = v4_set(0);
    o2.e = v_sel((a.e == 0) & (a.l == 0), v4_set(0), _mm256_sqrt_pd(m + a.e) * (1 + 0x1p-50));
    return vn_sel(big, o1, o2);
}
static inline vn v_half(vn a) { return (vn){a.h * 0.5, a.l * 0.5, a.e * 0.5}; }
/* the sign masks of dd_sign: certainly > 0, certainly < 0 */
static inline v4m v_pos(vn a) { return a.h > a.e + 2 * v_abs(a.l); }
static inline v4m v_negm(vn a) { return -a.h > a.e + 2 * v_abs(a.l); }
static inline v4m v_zero(vn a) { return (a.h == 0) & (a.l == 0) & (a.e == 0); }
static inline vn v_max0(vn a)
{
    v4m p = v_pos(a) | v_zero(a), n = v_negm(a);
    v4 hi = (a.h + v_abs(a.l) * 2 + a.e) * (1 + 0x1p-50);
    hi = v_sel(hi > 0, hi, v4_set(0));
    vn mid = {hi * 0.5, v4_set(0), hi * 0.5 * (1 + 0x1p-50)};
    vn zero = {v4_set(0), v4_set(0), v4_set(0)};
    return vn_sel(p, a, vn_sel(n, zero, mid));
}
static inline vn v_min1(vn a)
{
    v4m m = (a.h > 1) | ((a.h == 1) & (a.l > 0));
    return (vn){v_sel(m, v4_set(1), a.h), v_sel(m, v4_set(0), a.l), a.e};
}
static inline vn v_dot(const vn a[3], const vn b[3])
{
    vn o = v_mul(a[0], b[0]);
    o = v_add(o, v_mul(a[1], b[1]));
    return v_add(o, v_mul(a[2], b[2]));
}
/* dd_norm: *nz the lanes where |x| is exactly 0 (out 0), *cert where
 * |x| > 0 is certain */
static inline vn v_norm(vn out[3], const vn x[3], v4m *zero, v4m *cert)
{
    vn len = v_sqrt(v_dot(x, x));
    *zero = v_zero(len);
    *cert = v_pos(len);
    vn il = v_div(vn_d(1), len);
    vn z = {v4_set(0), v4_set(0), v4_set(0)};
    for (int c = 0; c < 3; c++)
        out[c] = vn_sel(*zero, z, v_mul(x[c], il));
    return len;
}
/* dd_pow1m lane by lane (n integral, the same for every lane), except
 * that a power below 2^-400 is not flushed: it is scaled by 2^400 (exact
 * for h, l and e alike, and the rules are homogeneous, so the scaled bound
 * is the bound of the scaled value), so that the lane's power is the
 * result times 2^E (*E, 0 where nothing was scaled). Before each product
 * the power lies in [2^-400, 4] and x in [2^-400, 1]: no product, error
 * term or bound leaves the normal range. *tiny: the lanes dd_pow1m would
 * bound from x's sign alone while x != 0 (C->tiny there). */
static vn v_pow1m(vn omx, double n, v4m *tiny, v4 *E)
{
    *E = v4_set(0);
    if (n == 0) return vn_d(1);
    vn x = v_sub(vn_d(1), omx);
    v4m pos = v_pos(x), zl = v_zero(x), ng = v_negm(x);
    v4m unc = ~(pos | ng | zl);
    v4m small = pos & (x.h < 0x1p-400);
    v4m bnd = unc | small;
    v4 sh = (v_abs(x.h) + 2 * v_abs(x.l) + x.e) * (1 + 0x1p-50);
    v4 b = v_sel(sh >= 1, v4_set(1), sh);
    vn rb = {b * 0.5, v4_set(0), b * 0.5 * (1 + 0x1p-50)};
    *tiny |= bnd & (x.h != 0);
    v4m loop = pos & ~small;
    vn z = {v4_set(0), v4_set(0), v4_set(0)};
    vn xx = vn_sel(loop, x, z);
    uint32_t k = (uint32_t)n;
    int top = 31;
    while (!(k >> top & 1u))
        top--;
    vn a = xx;
    v4 e2 = v4_set(0);
    for (int bit = top - 1; bit >= 0; bit--) {
        for (int step = 0; step < 2; step++) {
            if (step == 0) {
                a = v_mul(a, a);
                e2 = e2 * 2;
            } else if (k >> bit & 1u) {
                a = v_mul(a, xx);
            } else {
                break;
            }
            v4m f = loop & (a.h < 0x1p-400);
            if (v_any(f)) {
                v4 sc = v_sel(f, v4_set(0x1p400), v4_set(1));
                a.h *= sc;
                a.l *= sc;
                a.e *= sc;
                e2 -= v_sel(f, v4_set(400), v4_set(0));
            }
        }
    }
    *E = v_sel(loop, e2, v4_set(0));
    vn r = vn_sel(bnd, rb, a);
    return vn_sel(ng | zl, z, r);
}

/* 2^k for an integral k in [-1022, 1023] (exact) */
static inline v4 v_exp2i(v4 k)
{
    __m256i ki = _mm256_cvtepi32_epi64(_mm256_cvtpd_epi32(k));
    return (v4)_mm256_slli_epi64(_mm256_add_epi64(ki, _mm256_set1_epi64x(1023)), 52);
}

/* one light's contribution to the four lanes' accumulators (G(light_at));
 * live: the lanes it may reach, nospec: lanes without a viewer direction;
 * *bad: lanes with an undecided decision */
static void v_light_at(const struct phong__ddscene *X, const struct phong__ddlight *ll, const vn P[3],
                       const vn N[3], const vn V[3], v4m nospec, vn acc[3][3], v4m *bad, v4m *tiny,
                       v4m negl[3])
{
    const struct phong_light *src = ll->src;
    v4m live = ~(v4m){0, 0, 0, 0};
    vn L[3], t3[3], den = vn_d(1), spot = vn_d(1), d;
    if (src->type == PHONG_LIGHT_DIRECTIONAL) {
        for (int c = 0; c < 3; c++)
            L[c] = vn_b(&ll->L[c]);
    } else {
        for (int c = 0; c < 3; c++)
            t3[c] = v_sub(vn_b(&ll->pos[c]), P[c]);
        v4m zero, cert;
        d = v_norm(L, t3, &zero, &cert);
        *bad |= ~zero & ~cert;
        live &= cert;
        den = v_mul(vn_b(&ll->kq), d);
        den = v_add(den, vn_b(&ll->kl));
        den = v_mul(den, d);
        den = v_add(den, vn_b(&ll->kc));
        if (src->type == PHONG_LIGHT_SPOT && src->cutoff != 180) {
            if (!(src->cutoff == 90 && src->exponent > 0)) {
                vn S[3];
                for (int c = 0; c < 3; c++)
                    S[c] = vn_b(&ll->S[c]);
                vn t = v_neg(v_dot(L, S));
                t = v_sub(t, vn_b(&ll->cosc));
                t = v_add(t, vn_d(PHONG__EXACT_BAND));
                v4m out = v_negm(t), in = v_pos(t) | v_zero(t);
                *bad |= live & ~out & ~in;
                live &= in;
            }
            if (src->exponent != 0) {
                for (int c = 0; c < 3; c++)
                    t3[c] = v_add(L[c], vn_b(&ll->S[c]));
                vn omx = v_half(v_dot(t3, t3));
                v4m ty = (v4m){0, 0, 0, 0};
                v4 E;
                spot = v_pow1m(omx, src->exponent, &ty, &E);
                /* a scaled spot power: the lane goes through the one-point
                 * path (which flushes it, then long double) */
                *tiny |= live & (ty | (E < 0));
                *bad |= live & (E < 0);
            }
        }
    }
    vn g = v_div(spot, den);
    if (ll->has_a)
        for (int c = 0; c < 3; c++)
            acc[0][c] = vn_sel(live, v_add(acc[0][c], v_mul(vn_b(&ll->kla[c]), g)), acc[0][c]);
    vn ndl = v_min1(v_dot(N, L));
    v4m spec = ll->spec ? ~nospec : (v4m){0, 0, 0, 0};
    {
        /* spec lanes: on from ndl > BAND; the others: max(0, ndl) */
        vn t = v_sub(ndl, vn_d(PHONG__EXACT_BAND));
        v4m on = v_pos(t), off = v_negm(t) | v_zero(t);
        *bad |= live & spec & ~on & ~off;
        live &= ~spec | on;
        ndl = vn_sel(spec, ndl, v_max0(ndl));
    }
    if (ll->has_d) {
        vn f = v_mul(ndl, g);
        for (int c = 0; c < 3; c++)
            acc[1][c] = vn_sel(live, v_add(acc[1][c], v_mul(vn_b(&ll->kld[c]), f)), acc[1][c]);
    }
    live &= spec;
    if (!v_any(live)) return;
    vn omx;
    if (!X->blinn) {
        vn t = v_add(ndl, ndl);
        for (int c = 0; c < 3; c++)
            t3[c] = v_sub(v_sub(v_mul(t, N[c]), L[c]), V[c]);
        omx = v_half(v_dot(t3, t3));
    } else {
        vn H[3];
        for (int c = 0; c < 3; c++)
            t3[c] = v_add(L[c], V[c]);
        v4m zero, cert;
        vn dh = v_norm(H, t3, &zero, &cert);
        vn t = v_sub(dh, vn_d(PHONG__EXACT_BAND));
        v4m far = v_pos(t), near = v_negm(t) | v_zero(t);
        /* G(norm)'s -1 (|L + V| not certainly > 0) still asks decide(far) */
        *bad |= live & ~zero & ~far & ~near;
        v4m one = zero | near;
        for (int c = 0; c < 3; c++)
            t3[c] = v_sub(N[c], H[c]);
        omx = vn_sel(one, vn_d(1), v_half(v_dot(t3, t3)));
    }
    v4m ty = (v4m){0, 0, 0, 0};
    v4 E;
    vn f = v_pow1m(omx, X->shin, &ty, &E);
    *tiny |= live & ty;
    f = v_mul(f, g);
    v4m unscaled = E == 0;
    if (!v_any(live & ~unscaled)) {
        for (int c = 0; c < 3; c++)
            acc[2][c] = vn_sel(live, v_add(acc[2][c], v_mul(vn_b(&ll->kls[c]), f)), acc[2][c]);
        return;
    }
    /* A scaled power: the contribution is q 2^E, q = kls f. Where E >
     * -1000 and |q.h| 2^E >= 2^-900, q 2^E is formed (exact: every part
     * stays normal) and added; where E <= -2200, or (1 + 2^-50)(|q.h| +
     * |q.l| + q.e) 2^E <= 2^-1100 otherwise, it is negligible: *negl
     * records it, and the caller widens the bounds by it (v_eval). Other
     * lanes go through the one-point path. */
    v4 kneg = -1100 - E; /* 2^kneg: the largest negligible |q| (at most 2^1023 taken) */
    v4 kbig = -900 - E;  /* 2^kbig: the smallest |q.h| formed */
    v4m can_neg = (E <= -2200) | (kneg >= -1022);
    v4m can_big = (E > -1000) & (kbig <= 1023);
    v4 tneg = v_exp2i(v_sel(kneg >= -1022, v_sel(kneg <= 1023, kneg, v4_set(1023)), v4_set(0)));
    v4 tbig = v_exp2i(v_sel(can_big, kbig, v4_set(0)));
    v4 sc = v_exp2i(v_sel(can_big, E, v4_set(0)));
    for (int c = 0; c < 3; c++) {
        vn q = v_mul(vn_b(&ll->kls[c]), f);
        v4 qmax = (v_abs(q.h) + v_abs(q.l) + q.e) * (1 + 0x1p-50);
        v4m neg = ~unscaled & ((E <= -2200) | (can_neg & (qmax <= tneg)));
        v4m big = ~unscaled & ~neg & can_big & (v_abs(q.h) >= tbig);
        vn qs = {q.h * v_sel(big, sc, v4_set(1)), q.l * v_sel(big, sc, v4_set(1)),
                 q.e * v_sel(big, sc, v4_set(1))};
        acc[2][c] = vn_sel(live & (unscaled | big), v_add(acc[2][c], qs), acc[2][c]);
        negl[c] |= live & neg;
        *bad |= live & ~unscaled & ~neg & ~big;
        *tiny |= live & ~unscaled & ~neg & ~big;
    }
}

/* G(point) for four points; *bad: the lanes with a decision the bound
 * could not tell, *tinyp: those whose power was flushed (C->undec and
 * C->tiny of the one-point try) */
DD_NOIPA static void v_eval(const struct phong__exact *x, const double p[4][3], vn out[5][3], v4m *bad,
                            v4m *tinyp)
{
    const struct phong_scene *s = x->s;
    const struct phong__ddscene *X = &x->ds;
    v4m bd = (v4m){0, 0, 0, 0}, tiny = bd, negl[3] = {bd, bd, bd};
    vn dv[3], N0[3], P[3], N[3], V[3], acc[3][3];
    for (int c = 0; c < 3; c++) {
        v4 pc = {p[0][c], p[1][c], p[2][c], p[3][c]};
        v_two_sum(pc, v4_set(-s->center[c]), &dv[c].h, &dv[c].l);
        dv[c].e = v4_set(0);
        for (int k = 0; k < 3; k++)
            acc[k][c] = vn_d(0);
    }
    v4m zero, cert;
    (void)v_norm(N0, dv, &zero, &cert);
    for (int c = 0; c < 3; c++)
        P[c] = v_mul(vn_b(&X->r), N0[c]);
    v4m inside;
    if (X->persp) {
        inside = X->eye_inside > 0 ? ~bd : bd; /* eye_inside 0: not taken (v_ok) */
    } else {
        vn w[3];
        for (int c = 0; c < 3; c++) {
            w[c] = vn_b(&X->w[c]);
            V[c] = v_sub(P[c], vn_b(&X->Ep[c]));
        }
        vn a = v_dot(V, w);
        for (int c = 0; c < 3; c++)
            V[c] = v_sub(P[c], v_mul(a, w[c]));
        a = v_dot(V, V);
        vn b = v_mul(vn_b(&X->r), vn_b(&X->r));
        a = v_sub(a, b);
        b = v_mul(b, vn_d(PHONG__EXACT_BAND));
        a = v_add(a, b);
        inside = v_negm(a);
        bd |= ~inside & ~(v_pos(a) | v_zero(a));
    }
    for (int c = 0; c < 3; c++)
        N[c] = vn_sel(inside, v_neg(N0[c]), N0[c]);
    v4m nospec = (v4m){0, 0, 0, 0};
    if (X->localv) {
        for (int c = 0; c < 3; c++)
            dv[c] = v_sub(vn_b(&X->Ep[c]), P[c]);
        (void)v_norm(V, dv, &zero, &cert);
        bd |= ~zero & ~cert;
        nospec = ~cert;
    } else {
        for (int c = 0; c < 3; c++)
            V[c] = vn_b(&X->Vinf[c]);
    }
    for (size_t i = 0; i < s->nlights; i++)
        if (s->lights[i].type != PHONG_LIGHT_AMBIENT && x->dlt[i].active)
            v_light_at(X, &x->dlt[i], P, N, V, nospec, acc, &bd, &tiny, negl);
    for (int c = 0; c < 3; c++) {
        out[0][c] = vn_d(s->material.emission[c]);
        out[1][c] = v_add(vn_b(&X->ambsum[c]), acc[0][c]);
        out[2][c] = acc[1][c];
        out[3][c] = acc[2][c];
        out[4][c] = v_add(v_add(v_add(out[0][c], out[1][c]), out[2][c]), out[3][c]);
        /* the negligible contributions (each at most 2^-1100, at most
         * PHONG__EXACT_MAXL of them: below 2^-1094 together) widen the
         * bounds of specular and rgb: e (1 + 2^-50) where e >= 2^-1000
         * (the gain, rounded, is above 2^-1053), else e + 2^-1000 (rounded,
         * above e + 2^-1001). A specular sum that is exactly 0 stays so: the
         * exact value is below 2^-1094, and rounds to 0. */
        for (int k = 3; k < 5; k++) {
            v4m w = negl[c] & (k == 4 ? ~(v4m){0, 0, 0, 0} : ~v_zero(out[k][c]));
            v4 e = out[k][c].e;
            v4 wide = v_sel(e >= 0x1p-1000, e * (1 + 0x1p-50), e + 0x1p-1000);
            out[k][c].e = v_sel(w, wide, e);
        }
    }
    *bad = bd;
    *tinyp = tiny;
}

/* dd_round's quick cases on the four lanes of each of the first nv values
 * (VAL's order): d[k] the doubles, the returned bit 4 k + i set where lane
 * i of value k is done (exactly 0, or the interval within half the
 * smaller gap from h); the other lanes are for dd_round itself */
static uint64_t v_round(vn out[5][3], int nv, v4 d[15])
{
    uint64_t done = 0;
    for (int k = 0; k < nv; k++) {
        const vn *a = k < 3 ? &out[4][k] : &out[(k - 3) / 3][(k - 3) % 3]; /* VAL's order */
        v4 e = a->e * (1 + 0x1p-35), h = a->h, l = a->l;
        v4m zero = (h == 0) & (l == 0) & (e == 0);
        v4 gap = h - (v4)((v4m)h - 1); /* h - next_down(h), for h > 0 */
        v4m fast = (h > 0) & (h <= DBL_MAX) & (e < DD_INF) & (v_abs(l) < DD_INF) &
                   ((v_abs(l) + e) * (1 + 0x1p-50) < gap * 0.5);
        if (k < 3) fast &= h < 1;
        v4m ok = zero | fast;
        d[k] = v_sel(fast, h, v4_set(0));
        for (int i = 0; i < 4; i++)
            if (ok[i]) done |= 1ull << (4 * k + i);
    }
    return done;
}

/* v_eval's values and 1, or 0 when the flags show an overflow or an
 * underflow during it */
static int v_try(const struct phong__exact *x, const double p[4][3], vn out[5][3], v4m *bad, v4m *tiny)
{
    unsigned csr = _mm_getcsr();
    if (csr & DD_MODES) return 0;
    _mm_setcsr(csr & ~DD_FLAGS);
    __asm__ volatile("" ::: "memory");
    v_eval(x, p, out, bad, tiny);
    __asm__ volatile("" ::: "memory");
    return !(_mm_getcsr() & DD_FLAGS);
}

#if defined(__clang__)
#pragma clang attribute pop
#else
#pragma GCC pop_options
#endif
#else
#define PHONG__DD 0
#endif

/* ---- the MPFR arithmetic: the same analysis at p bits ---- */

typedef struct {
    mpfr_t v;
    long double e;
} mpn;
struct mp_ctx {
    int undec, cap;
    mpfr_prec_t p;
    long double u; /* 2^-p */
};
struct mp_light {
    const struct phong_light *src;
    mpn L[3], pos[3], S[3], cosc, kc, kl, kq;
    mpn kla[3], kld[3], kls[3];
    bool spec, has_a, has_d, active;
};
struct mp_scene {
    mpn r, Ep[3], w[3], Vinf[3], ambsum[3];
    int eye_inside;
    bool persp, localv, blinn;
    double shin;
};

/* bounds on |v| from its exponent alone (2^(E-1) <= |v| < 2^E): within a
 * factor 2, which costs the bounds one bit of the 128 and more; far cheaper
 * than converting v */
static inline long double mp_up(const mpfr_t v)
{
    return mpfr_zero_p(v) ? 0 : ldexpl(1, (int)mpfr_get_exp(v));
}
static inline long double mp_dn(const mpfr_t v)
{
    return mpfr_zero_p(v) ? 0 : ldexpl(1, (int)mpfr_get_exp(v) - 1);
}
/* the rounding of a result whose ternary value is t */
static inline long double mp_r(const struct mp_ctx *C, const mpfr_t v, int t)
{
    return t ? mp_up(v) * C->u + ETA : 0;
}

static void mp_set_d(struct mp_ctx *C, mpn *o, double d)
{
    (void)C;
    mpfr_set_d(o->v, d, MPFR_RNDN); /* exact: p >= 53 */
    o->e = 0;
}
static void mp_set(struct mp_ctx *C, mpn *o, const mpn *a)
{
    (void)C;
    mpfr_set(o->v, a->v, MPFR_RNDN); /* same precision: exact */
    o->e = a->e;
}
static void mp_add(struct mp_ctx *C, mpn *o, const mpn *a, const mpn *b)
{
    long double e = a->e + b->e;
    int t = mpfr_add(o->v, a->v, b->v, MPFR_RNDN);
    o->e = (e + mp_r(C, o->v, t)) * INFL;
}
static void mp_sub(struct mp_ctx *C, mpn *o, const mpn *a, const mpn *b)
{
    long double e = a->e + b->e;
    int t = mpfr_sub(o->v, a->v, b->v, MPFR_RNDN);
    o->e = (e + mp_r(C, o->v, t)) * INFL;
}
static void mp_sub_dd(struct mp_ctx *C, mpn *o, const mpn *a, const mpn *b) { mp_sub(C, o, a, b); }
static void mp_mul(struct mp_ctx *C, mpn *o, const mpn *a, const mpn *b)
{
    long double e = mp_up(a->v) * b->e + mp_up(b->v) * a->e + a->e * b->e;
    int t = mpfr_mul(o->v, a->v, b->v, MPFR_RNDN);
    o->e = (e + mp_r(C, o->v, t)) * INFL;
}
static void mp_div(struct mp_ctx *C, mpn *o, const mpn *a, const mpn *b)
{
    long double bd = mp_dn(b->v), ea = a->e, eb = b->e;
    if (!(bd > eb)) {
        mpfr_set_zero(o->v, 1);
        o->e = LD_INF;
        return;
    }
    int t = mpfr_div(o->v, a->v, b->v, MPFR_RNDN);
    o->e = ((ea + mp_up(o->v) * eb) / (bd - eb) * INFL + mp_r(C, o->v, t)) * INFL;
}
static void mp_sqrt(struct mp_ctx *C, mpn *o, const mpn *a)
{
    long double ea = a->e;
    if (mpfr_sgn(a->v) > 0 && mp_dn(a->v) > ea) {
        int t = mpfr_sqrt(o->v, a->v, MPFR_RNDN);
        o->e = (ea / mp_dn(o->v) * INFL + mp_r(C, o->v, t)) * INFL;
    } else {
        long double m = mpfr_sgn(a->v) > 0 ? mp_up(a->v) : 0;
        if (mpfr_sgn(a->v) < 0)
            mpfr_set_zero(o->v, 1);
        else
            mpfr_sqrt(o->v, a->v, MPFR_RNDN);
        o->e = ea == 0 && m == 0 ? 0 : sqrtl(m + ea) * INFL + ETA;
    }
}
static void mp_neg(mpn *o, const mpn *a)
{
    mpfr_neg(o->v, a->v, MPFR_RNDN);
    o->e = a->e;
}
static void mp_half(struct mp_ctx *C, mpn *o, const mpn *a)
{
    (void)C;
    mpfr_div_2ui(o->v, a->v, 1, MPFR_RNDN);
    o->e = a->e * 0.5L;
}
static int mp_sign(const mpn *a)
{
    int s = mpfr_sgn(a->v);
    if (s == 0 || !(mp_dn(a->v) > a->e)) return 0;
    return s;
}
static int mp_zero(const mpn *a) { return mpfr_zero_p(a->v) && a->e == 0; }
static void mp_max0(struct mp_ctx *C, mpn *o, const mpn *a)
{
    (void)C;
    int s = mpfr_sgn(a->v);
    long double d = mp_dn(a->v);
    if (s > 0 && d >= a->e) { /* certainly >= 0 */
        mp_set(C, o, a);
    } else if (s <= 0 && d >= a->e) { /* certainly <= 0 (or exactly 0) */
        mpfr_set_zero(o->v, 1);
        o->e = 0;
    } else {
        long double hi = ((s > 0 ? mp_up(a->v) : 0) + a->e) * INFL;
        mpfr_set_ld(o->v, hi * 0.5L, MPFR_RNDN);
        o->e = hi * 0.5L * INFL;
    }
}
static void mp_min1(struct mp_ctx *C, mpn *o, const mpn *a)
{
    mp_set(C, o, a);
    if (mpfr_cmp_ui(o->v, 1) > 0) mpfr_set_ui(o->v, 1, MPFR_RNDN);
}
static void mp_pow1m(struct mp_ctx *C, mpn *o, const mpn *omx, double n)
{
    if (n == 0) {
        mp_set_d(C, o, 1);
        return;
    }
    mpn x;
    mpfr_init2(x.v, C->p);
    x.e = 0;
    {
        int t = mpfr_ui_sub(x.v, 1, omx->v, MPFR_RNDN); /* x = 1 - omx */
        x.e = (omx->e + mp_r(C, x.v, t)) * INFL;
    }
    int s = mpfr_sgn(x.v);
    long double xd = mp_dn(x.v);
    if (s <= 0 && xd >= x.e) { /* certainly s <= 0: max(0, s)^n = 0 */
        mpfr_set_zero(o->v, 1);
        o->e = 0;
    } else if (!(s > 0 && xd > x.e)) {
        /* s in [0, s_hi]: the power in [0, s_hi^n] */
        long double sh = ((s > 0 ? mp_up(x.v) : 0) + x.e) * INFL;
        long double b = sh >= 1  ? 1
                        : n >= 1 ? sh
                                 : powl(sh, (long double)n) * (1 + LD_LIBM) * INFL + LDBL_MIN;
        mpfr_set_ld(o->v, b * 0.5L, MPFR_RNDN);
        o->e = b * 0.5L * INFL;
    } else {
        long double D = (long double)n * x.e / (xd - x.e) * INFL * INFL;
        if (!(D <= 0.5L)) {
            mpfr_set_zero(o->v, 1);
            o->e = LD_INF;
        } else {
            int t;
            if (n == floor(n) && n <= 4294967295.0) {
                t = mpfr_pow_ui(o->v, x.v, (unsigned long)n, MPFR_RNDN);
            } else {
                mpfr_t nn;
                mpfr_init2(nn, 64);
                mpfr_set_d(nn, n, MPFR_RNDN);
                t = mpfr_pow(o->v, x.v, nn, MPFR_RNDN);
                mpfr_clear(nn);
            }
            o->e = (mp_up(o->v) * (1 + 2 * C->u) * (D + D * D) * INFL + mp_r(C, o->v, t)) * INFL;
        }
    }
    mpfr_clear(x.v);
}
static void mp_cosdeg(struct mp_ctx *C, mpn *o, double deg)
{
    mpn a, b;
    mpfr_init2(a.v, C->p);
    mpfr_init2(b.v, C->p);
    int t = mpfr_const_pi(a.v, MPFR_RNDN);
    a.e = mp_r(C, a.v, t);
    mp_set_d(C, &b, deg);
    mp_mul(C, &a, &a, &b);
    mp_set_d(C, &b, 180);
    mp_div(C, &a, &a, &b);
    t = mpfr_cos(o->v, a.v, MPFR_RNDN);
    o->e = (a.e + mp_r(C, o->v, t)) * INFL;
    mpfr_clear(a.v);
    mpfr_clear(b.v);
}

#define NUM mpn
#define CTX struct mp_ctx
#define LIGHT struct mp_light
#define SCENE struct mp_scene
#define G(name) mp_##name
#define INIT(C, x) (mpfr_init2((x).v, (C)->p), (x).e = 0)
#define CLEAR(x) mpfr_clear((x).v)
#define OWN_VEC 0
#include "core/phong_exact_eval.inc"
#undef NUM
#undef CTX
#undef LIGHT
#undef SCENE
#undef G
#undef INIT
#undef CLEAR
#undef OWN_VEC

/* ---- rounding and the Ziv loop ---- */

static int ld_round(const ldn *a, int clamp, double *d)
{
    return round_pair(a->v, 0, a->e, clamp, d);
}

/* the same for MPFR; center: round v alone (the last precision) */
static int mp_round(const struct mp_ctx *C, const mpn *a, int clamp, int center, double *d)
{
    if (!(a->e < LD_INF) && !center) return 0;
    mpfr_t lo, hi;
    mpfr_inits2(C->p + 64, lo, hi, (mpfr_ptr)0);
    if (center || !(a->e < LD_INF)) {
        mpfr_set(lo, a->v, MPFR_RNDN);
        mpfr_set(hi, a->v, MPFR_RNDN);
    } else {
        mpfr_set_ld(hi, a->e, MPFR_RNDU);
        mpfr_sub(lo, a->v, hi, MPFR_RNDD);
        mpfr_add(hi, a->v, hi, MPFR_RNDU);
    }
    if (mpfr_sgn(lo) < 0) mpfr_set_zero(lo, 1);
    if (mpfr_sgn(hi) < 0) mpfr_set_zero(hi, 1);
    if (clamp) {
        if (mpfr_cmp_ui(lo, 1) > 0) mpfr_set_ui(lo, 1, MPFR_RNDN);
        if (mpfr_cmp_ui(hi, 1) > 0) mpfr_set_ui(hi, 1, MPFR_RNDN);
    }
    double dl = finite_or_max(mpfr_get_d(lo, MPFR_RNDN)),
           dh = finite_or_max(mpfr_get_d(hi, MPFR_RNDN));
    mpfr_clears(lo, hi, (mpfr_ptr)0);
    if (dl != dh) return 0;
    *d = dl + 0.0;
    return 1;
}

/* 1 if long double arithmetic rounds to LDBL_MANT_DIG bits as its type says
 * (volatile: the probe must run on the machine, not in the compiler) */
static bool ld_precise(void)
{
    volatile long double one = 1, tiny = LDBL_EPSILON, half = LDBL_EPSILON / 2;
    volatile long double a = one + tiny, b = one + half, c = a - one;
    return LDBL_MANT_DIG >= 64 && c == tiny && b == one;
}

/* A per-scene constant of the long double try taken from the pairs' one
 * when that bound is tighter: |exact - h| <= |exact - (h + l)| + |l|, so h
 * with the bound |l| + e is as valid as the long double chain's own value
 * and bound, and near half an ulp instead of the few ulps a chain of
 * roundings charges (the directions w and L, the cutoffs' cosines); the
 * points' bounds start from these */
static void ld_from_pair(ldn *o, const xxn *a)
{
    long double e = fabsl(a->l) + a->e;
    if (e < o->e) {
        o->v = a->h;
        o->e = e;
    }
}
static void ld_from_pairs(ldn *o, const xxn *a, int n)
{
    for (int i = 0; i < n; i++)
        ld_from_pair(&o[i], &a[i]);
}

#if PHONG__DD
static bool x86_avx2(void) { return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"); }
#endif

/* an exponent the double-double try's binary powering takes */
static inline bool dd_integral(double n) { return n >= 0 && n == floor(n) && n <= 4294967295.0; }

void phong__exact_init(struct phong__exact *x, const struct phong_scene *s)
{
    struct ld_ctx C = {0, 0};
    memset(x, 0, sizeof *x);
    x->s = s;
    x->ld_ok = ld_precise();
    ld_scene_prep(&C, s, x);
    x->nl = s->nlights < PHONG__EXACT_MAXL ? s->nlights : PHONG__EXACT_MAXL;
    for (size_t i = 0; i < x->nl; i++)
        if (s->lights[i].type != PHONG_LIGHT_AMBIENT)
            ld_light_prep(&C, s, &s->lights[i], &x->lt[i]);
    struct xx_ctx D = {0, 0};
    xx_scene_prep(&D, s, &x->xs);
    for (size_t i = 0; i < x->nl; i++)
        if (s->lights[i].type != PHONG_LIGHT_AMBIENT)
            xx_light_prep(&D, s, &s->lights[i], &x->xlt[i]);
    ld_from_pair(&x->r, &x->xs.r);
    ld_from_pairs(x->Ep, x->xs.Ep, 3);
    ld_from_pairs(x->w, x->xs.w, 3);
    ld_from_pairs(x->Vinf, x->xs.Vinf, 3);
    ld_from_pairs(x->ambsum, x->xs.ambsum, 3);
    for (size_t i = 0; i < x->nl; i++) {
        if (s->lights[i].type == PHONG_LIGHT_AMBIENT) continue;
        struct phong__xlight *o = &x->lt[i];
        const struct phong__xxlight *a = &x->xlt[i];
        ld_from_pairs(o->L, a->L, 3);
        ld_from_pairs(o->pos, a->pos, 3);
        ld_from_pairs(o->S, a->S, 3);
        ld_from_pairs(o->kla, a->kla, 3);
        ld_from_pairs(o->kld, a->kld, 3);
        ld_from_pairs(o->kls, a->kls, 3);
        ld_from_pair(&o->cosc, &a->cosc);
        ld_from_pair(&o->kc, &a->kc);
        ld_from_pair(&o->kl, &a->kl);
        ld_from_pair(&o->kq, &a->kq);
    }
#if PHONG__DD
    x->dd_ok = __builtin_cpu_supports("fma") && s->nlights <= PHONG__EXACT_MAXL &&
               dd_integral(s->material.shininess) && dd_flags_work();
    for (size_t i = 0; i < s->nlights; i++)
        if (s->lights[i].type == PHONG_LIGHT_SPOT && !dd_integral(s->lights[i].exponent)) x->dd_ok = false;
    if (x->dd_ok) dd_init(x, s);
    x->v_ok = x->dd_ok && x86_avx2() && (!x->ds.persp || x->ds.eye_inside != 0);
#endif
    mpfr_free_cache2(MPFR_FREE_LOCAL_CACHE); /* the cutoffs' pi (see phong__exact_point) */
}

int phong__exact_dd(const struct phong__exact *x, const double p[3], int terms)
{
#if PHONG__DD
    if (!x->dd_ok) return -1;
    ddn out[5][3];
    int undec, tiny;
    if (!dd_try(x, p, out, &undec, &tiny)) return -1;
    if (undec) return 0;
    for (int k = 0; k < (terms ? 15 : 3); k++) {
        double d;
        if (!dd_round(k < 3 ? &out[4][k] : &out[(k - 3) / 3][(k - 3) % 3], k < 3, &d)) return 0;
    }
    return 1;
#else
    (void)x;
    (void)p;
    (void)terms;
    return -1;
#endif
}

/* value k of 15: rgb channel k (k < 3), else term (k - 3) / 3, channel (k - 3) % 3 */
#define VAL(out, k) ((k) < 3 ? &(out)[4][k] : &(out)[((k)-3) / 3][((k)-3) % 3])
#define DST(rgb, t, k) ((k) < 3 ? &(rgb)[k] : &(t)[((k)-3) / 3][((k)-3) % 3])

static unsigned exact_rest(const struct phong__exact *x, const double p[3], double rgb[3], double t[4][3],
                           bool done[15], int left, bool ld_try);

unsigned phong__exact_point(const struct phong__exact *x, const double p[3], double rgb[3],
                            double t[4][3])
{
    const int nv = t ? 15 : 3;
    bool done[15] = {false};
    int left = nv;
    bool ld_try = x->ld_ok;
#if PHONG__DD
    if (x->dd_ok) {
        ddn out[5][3];
        int undec, tiny;
        /* the long double try cannot add to a double-double one that ran
         * (only to one the flags discarded, or one that flushed a power) */
        if (dd_try(x, p, out, &undec, &tiny)) {
            ld_try = x->ld_ok && tiny;
            if (!undec)
                for (int k = 0; k < nv; k++)
                    if (dd_round(VAL(out, k), k < 3, DST(rgb, t, k))) {
                        done[k] = true;
                        left--;
                    }
        }
        if (!left) return 0;
    }
#endif
    return exact_rest(x, p, rgb, t, done, left, ld_try);
}

/* The tries after the double-double one for the values not done (left of
 * them): long double if ld_try, then the pairs and MPFR */
static unsigned exact_rest(const struct phong__exact *x, const double p[3], double rgb[3], double t[4][3],
                           bool done[15], int left, bool ld_try)
{
    const struct phong_scene *s = x->s;
    const int nv = t ? 15 : 3;
    if (ld_try) {
        struct ld_ctx C = {0, 0};
        ldn out[5][3];
        ld_point(&C, s, x, x->lt, x->nl, p, out);
        if (!C.undec)
            for (int k = 0; k < nv; k++)
                if (!done[k] && ld_round(VAL(out, k), k < 3, DST(rgb, t, k))) {
                    done[k] = true;
                    left--;
                }
    }
    if (!left) return 0;
    if (x->ld_ok) {
        struct xx_ctx C = {0, 0};
        xxn out[5][3];
        xx_point(&C, s, &x->xs, x->xlt, x->nl, p, out);
        if (!C.undec)
            for (int k = 0; k < nv; k++)
                if (!done[k] && xx_round(VAL(out, k), k < 3, DST(rgb, t, k))) {
                    done[k] = true;
                    left--;
                }
    }
    if (!left) return 1;
    mpfr_prec_t prec;
    for (prec = 128;; prec *= 2) {
        struct mp_ctx C = {0, prec >= PHONG__EXACT_PREC_MAX, prec, ldexpl(1, -(int)prec)};
        struct mp_scene X;
        mpfr_init2(X.r.v, prec);
        for (int c = 0; c < 3; c++) {
            mpfr_init2(X.Ep[c].v, prec);
            mpfr_init2(X.w[c].v, prec);
            mpfr_init2(X.Vinf[c].v, prec);
            mpfr_init2(X.ambsum[c].v, prec);
        }
        mpn out[5][3];
        for (int k = 0; k < 5; k++)
            for (int c = 0; c < 3; c++)
                mpfr_init2(out[k][c].v, prec);
        mp_scene_prep(&C, s, &X);
        mp_point(&C, s, &X, NULL, 0, p, out);
        if (!C.undec)
            for (int k = 0; k < nv; k++)
                if (!done[k] && mp_round(&C, VAL(out, k), k < 3, C.cap, DST(rgb, t, k))) {
                    done[k] = true;
                    left--;
                }
        for (int k = 0; k < 5; k++)
            for (int c = 0; c < 3; c++)
                mpfr_clear(out[k][c].v);
        mpfr_clear(X.r.v);
        for (int c = 0; c < 3; c++) {
            mpfr_clear(X.Ep[c].v);
            mpfr_clear(X.w[c].v);
            mpfr_clear(X.Vinf[c].v);
            mpfr_clear(X.ambsum[c].v);
        }
        if (!left || C.cap) break;
    }
    /* MPFR keeps pi and the like per thread; a thread of the caller's that
     * ends would lose them: give them back now (this try is rare) */
    mpfr_free_cache2(MPFR_FREE_LOCAL_CACHE);
    return (unsigned)prec;
}

void phong__exact_point4(const struct phong__exact *x, const double (*p)[3], double (*rgb)[3],
                         double (*t)[4][3])
{
#if PHONG__DD
    if (x->v_ok) {
        vn out[5][3];
        v4m undec, tiny;
        const int nv = t ? 15 : 3;
        if (!v_try(x, p, out, &undec, &tiny)) { /* the flags: each point by itself */
            for (int i = 0; i < 4; i++)
                phong__exact_point(x, p[i], rgb[i], t ? t[i] : NULL);
            return;
        }
        /* as phong__exact_point goes on from its double-double try */
        v4 d[15];
        uint64_t quick = v_round(out, nv, d);
        for (int i = 0; i < 4; i++) {
            bool done[15] = {false};
            int left = nv;
            if (!undec[i])
                for (int k = 0; k < nv; k++) {
                    double *dst = DST(rgb[i], t ? t[i] : NULL, k);
                    if (quick >> (4 * k + i) & 1) {
                        *dst = d[k][i];
                    } else {
                        const vn *a = VAL(out, k);
                        ddn one = {a->h[i], a->l[i], a->e[i]};
                        if (!dd_round(&one, k < 3, dst)) continue;
                    }
                    done[k] = true;
                    left--;
                }
            if (left) exact_rest(x, p[i], rgb[i], t ? t[i] : NULL, done, left, x->ld_ok && tiny[i]);
        }
        return;
    }
#endif
    for (int i = 0; i < 4; i++)
        phong__exact_point(x, p[i], rgb[i], t ? t[i] : NULL);
}

int phong__exact_v(const struct phong__exact *x, const double (*p)[3], int terms)
{
#if PHONG__DD
    if (!x->v_ok) return -1;
    vn out[5][3];
    v4m bad, tiny;
    if (!v_try(x, p, out, &bad, &tiny)) return -1;
    int done = 0;
    for (int i = 0; i < 4; i++) {
        int k = 0;
        if (!bad[i])
            for (; k < (terms ? 15 : 3); k++) {
                const vn *a = VAL(out, k);
                ddn one = {a->h[i], a->l[i], a->e[i]};
                double d;
                if (!dd_round(&one, k < 3, &d)) break;
            }
        if (!bad[i] && k == (terms ? 15 : 3)) done |= 1 << i;
    }
    return done;
#else
    (void)x;
    (void)p;
    (void)terms;
    return -1;
#endif
}

int phong__exact_round_dd(double h, double l, double e, int clamp, double *d)
{
#if PHONG__DD
    ddn a = {h, l, e};
    return dd_round(&a, clamp, d);
#else
    (void)h;
    (void)l;
    (void)e;
    (void)clamp;
    (void)d;
    return -1;
#endif
}

int phong__exact_round_v(const double h[4], const double l[4], const double e[4], int clamp, double d[4])
{
#if PHONG__DD
    if (!x86_avx2()) return -1;
    vn out[5][3];
    memset(out, 0, sizeof out);
    vn *a = clamp ? &out[4][0] : &out[0][0]; /* rgb 0 or emission 0 */
    for (int i = 0; i < 4; i++) {
        a->h[i] = h[i];
        a->l[i] = l[i];
        a->e[i] = e[i];
    }
    v4 dv[15];
    uint64_t done = v_round(out, 15, dv);
    int k = clamp ? 0 : 3, m = 0;
    for (int i = 0; i < 4; i++) {
        d[i] = dv[k][i];
        m |= (int)(done >> (4 * k + i) & 1) << i;
    }
    return m;
#else
    (void)h;
    (void)l;
    (void)e;
    (void)clamp;
    (void)d;
    return -1;
#endif
}
