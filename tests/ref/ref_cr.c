/* ref_cr.c -- see ref_cr.h. The contract's formulas, literally, in MPFI. */
#include "ref_cr.h"

#include <float.h>
#include <math.h>
#include <mpfi.h>
#include <string.h>

static mpfr_prec_t prec;
static long last_prec;

typedef struct {
    mpfi_t c[3];
} ivec;

#define TMP(x)                                                                                     \
    mpfi_t x;                                                                                      \
    mpfi_init2(x, prec)

static void iv_init(ivec *a)
{
    for (int i = 0; i < 3; i++)
        mpfi_init2(a->c[i], prec);
}
static void iv_clear(ivec *a)
{
    for (int i = 0; i < 3; i++)
        mpfi_clear(a->c[i]);
}
static void iv_setd(ivec *a, const double d[3])
{
    for (int i = 0; i < 3; i++)
        mpfi_set_d(a->c[i], d[i]);
}
static void iv_dot(mpfi_t o, const ivec *a, const ivec *b)
{
    TMP(t);
    mpfi_mul(o, a->c[0], b->c[0]);
    for (int i = 1; i < 3; i++) {
        mpfi_mul(t, a->c[i], b->c[i]);
        mpfi_add(o, o, t);
    }
    mpfi_clear(t);
}
/* o = a / |a| (o may be a); len = |a| */
static void iv_norm(ivec *o, mpfi_t len, const ivec *a)
{
    iv_dot(len, a, a);
    mpfi_sqrt(len, len);
    for (int i = 0; i < 3; i++)
        mpfi_div(o->c[i], a->c[i], len);
}

/* lower bound of |x| <= tol: the decision at x is ambiguous */
static int near(const mpfi_t x, double tol)
{
    if (mpfi_has_zero(x) > 0) return 1;
    mpfr_t l, r;
    mpfr_inits2(prec, l, r, (mpfr_ptr)0);
    mpfi_get_left(l, x);
    mpfi_get_right(r, x);
    mpfr_abs(l, l, MPFR_RNDD);
    mpfr_abs(r, r, MPFR_RNDD);
    int n = mpfr_cmp_d(l, tol) <= 0 || mpfr_cmp_d(r, tol) <= 0;
    mpfr_clears(l, r, (mpfr_ptr)0);
    return n;
}
/* 1 if x is certainly > 0 */
static int ispos(const mpfi_t x)
{
    mpfr_t l;
    mpfr_init2(l, prec);
    mpfi_get_left(l, x);
    int p = mpfr_sgn(l) > 0;
    mpfr_clear(l);
    return p;
}

/* the ambiguous decisions: their count and the sides asked for */
static int namb;
static unsigned want;
static int side(void)
{
    int b = namb < 16 ? namb : 15;
    namb++;
    return (want >> b) & 1;
}

/* o = max(0, x) */
static void max0(mpfi_t o, const mpfi_t x)
{
    mpfr_t l, r;
    mpfr_inits2(prec, l, r, (mpfr_ptr)0);
    mpfi_get_left(l, x);
    mpfi_get_right(r, x);
    if (mpfr_sgn(l) < 0) mpfr_set_zero(l, 1);
    if (mpfr_sgn(r) < 0) mpfr_set_zero(r, 1);
    mpfi_interv_fr(o, l, r);
    mpfr_clears(l, r, (mpfr_ptr)0);
}

/* o = max(0, x)^e with y^0 = 1 for every y >= 0: exact powering for an
 * integral e up to 2^20 (exact inputs stay exact), else exp(e log y) */
static void powe(mpfi_t o, const mpfi_t xin, double e)
{
    if (e == 0) {
        mpfi_set_ui(o, 1);
        return;
    }
    TMP(x);
    max0(x, xin);
    if (e == floor(e) && e <= 1048576) {
        unsigned long n = (unsigned long)e;
        TMP(a);
        mpfi_set_ui(a, 1);
        for (int b = 20; b >= 0; b--) {
            mpfi_sqr(a, a);
            if (n >> b & 1) mpfi_mul(a, a, x);
        }
        mpfi_set(o, a);
        mpfi_clear(a);
    } else {
        mpfr_t l, r, ee;
        mpfr_inits2(prec, l, r, ee, (mpfr_ptr)0);
        mpfi_get_left(l, x);
        mpfi_get_right(r, x);
        mpfr_set_d(ee, e, MPFR_RNDN);
        /* y^e is increasing in y >= 0: the ends' powers, rounded outwards */
        mpfr_pow(l, l, ee, MPFR_RNDD);
        mpfr_pow(r, r, ee, MPFR_RNDU);
        mpfi_interv_fr(o, l, r);
        mpfr_clears(l, r, ee, (mpfr_ptr)0);
    }
    mpfi_clear(x);
}

/* the terms T[t][c] at P with normal N, viewer V (NULL: E = P) */
static void shade(const struct phong_scene *s, const ivec *P, const ivec *N, const ivec *V,
                  mpfi_t T[4][3])
{
    const struct phong_material *m = &s->material;
    ivec L, R, S;
    iv_init(&L);
    iv_init(&R);
    iv_init(&S);
    TMP(k);
    TMP(g);
    TMP(d);
    TMP(ndl);
    TMP(sv);
    TMP(f);
    TMP(cc);
    for (int c = 0; c < 3; c++) {
        mpfi_set_d(T[0][c], m->emission[c]);
        for (int t = 1; t < 4; t++)
            mpfi_set_ui(T[t][c], 0);
    }
    for (size_t l = 0; l < s->nlights; l++) {
        const struct phong_light *Lt = &s->lights[l];
        if (Lt->type == PHONG_LIGHT_AMBIENT) {
            for (int c = 0; c < 3; c++) {
                mpfi_set_d(k, m->ambient[c]);
                mpfi_mul_d(k, k, Lt->color[c]);
                mpfi_add(T[1][c], T[1][c], k);
            }
            continue;
        }
        int has_spec = 0;
        for (int c = 0; c < 3; c++)
            has_spec |= m->specular[c] != 0 && Lt->specular[c] != 0;
        mpfi_set_ui(g, 1); /* att * spot */
        if (Lt->type == PHONG_LIGHT_DIRECTIONAL) {
            for (int i = 0; i < 3; i++)
                mpfi_set_d(L.c[i], -Lt->direction[i]);
            iv_norm(&L, d, &L);
        } else {
            ivec pos;
            iv_init(&pos);
            iv_setd(&pos, Lt->position);
            for (int i = 0; i < 3; i++)
                mpfi_sub(L.c[i], pos.c[i], P->c[i]);
            iv_clear(&pos);
            iv_dot(d, &L, &L);
            mpfi_sqrt(d, d);
            /* a light at d = 0 contributes nothing */
            if (mpfi_has_zero(d) > 0 && (!side() || !ispos(d))) continue;
            for (int i = 0; i < 3; i++)
                mpfi_div(L.c[i], L.c[i], d);
            /* att = 1 / (kc + kl d + kq d^2) */
            mpfi_mul_d(f, d, Lt->attenuation[2]);
            mpfi_add_d(f, f, Lt->attenuation[1]);
            mpfi_mul(f, f, d);
            mpfi_add_d(f, f, Lt->attenuation[0]);
            mpfi_ui_div(g, 1, f);
            if (Lt->type == PHONG_LIGHT_SPOT && Lt->cutoff != 180) {
                for (int i = 0; i < 3; i++)
                    mpfi_set_d(S.c[i], Lt->direction[i]);
                iv_norm(&S, f, &S);
                iv_dot(cc, &L, &S);
                mpfi_neg(cc, cc); /* c = -L.S */
                if (Lt->cutoff == 90) {
                    mpfi_set_ui(f, 0);
                } else {
                    mpfi_const_pi(f);
                    mpfi_mul_d(f, f, Lt->cutoff);
                    mpfi_div_ui(f, f, 180);
                    mpfi_cos(f, f);
                }
                mpfi_sub(f, cc, f); /* c - cos(cutoff) */
                int in = near(f, 1e-14) ? side() : ispos(f) || mpfi_has_zero(f) > 0;
                if (!in) continue;
                powe(f, cc, Lt->exponent);
                mpfi_mul(g, g, f);
            }
        }
        for (int c = 0; c < 3; c++) {
            mpfi_set_d(k, m->ambient[c]);
            mpfi_mul_d(k, k, Lt->ambient[c]);
            mpfi_mul(k, k, g);
            mpfi_add(T[1][c], T[1][c], k);
        }
        iv_dot(ndl, N, &L);
        int lit;
        if (has_spec && V)
            lit = near(ndl, 1e-14) ? side() : ispos(ndl);
        else
            lit = 1;        /* max(0, ndl) below is the whole story */
        if (!lit) continue; /* nothing but the light's ambient term */
        max0(ndl, ndl);
        mpfi_set_ui(sv, 0);
        if (has_spec && V) {
            if (s->specular_model == PHONG_MODEL_PHONG) {
                /* R = 2 ndl N - L, s = max(0, R.V) */
                mpfi_mul_ui(f, ndl, 2);
                for (int i = 0; i < 3; i++) {
                    mpfi_mul(R.c[i], f, N->c[i]);
                    mpfi_sub(R.c[i], R.c[i], L.c[i]);
                }
                iv_dot(f, &R, V);
                powe(sv, f, m->shininess);
            } else {
                /* H = norm(L + V), s = max(0, N.H); s = 0 where L + V = 0 */
                for (int i = 0; i < 3; i++)
                    mpfi_add(R.c[i], L.c[i], V->c[i]);
                iv_dot(f, &R, &R);
                mpfi_sqrt(f, f);
                int nz = near(f, 1e-14) ? side() : 1;
                if (nz) {
                    for (int i = 0; i < 3; i++)
                        mpfi_div(R.c[i], R.c[i], f);
                    iv_dot(f, N, &R);
                } else {
                    mpfi_set_ui(f, 0);
                }
                powe(sv, f, m->shininess);
            }
        }
        for (int c = 0; c < 3; c++) {
            mpfi_set_d(k, m->diffuse[c]);
            mpfi_mul_d(k, k, Lt->diffuse[c]);
            mpfi_mul(k, k, ndl);
            mpfi_mul(k, k, g);
            mpfi_add(T[2][c], T[2][c], k);
            if (has_spec && V) {
                mpfi_set_d(k, m->specular[c]);
                mpfi_mul_d(k, k, Lt->specular[c]);
                mpfi_mul(k, k, sv);
                mpfi_mul(k, k, g);
                mpfi_add(T[3][c], T[3][c], k);
            }
        }
    }
    iv_clear(&L);
    iv_clear(&R);
    iv_clear(&S);
    mpfi_clear(k);
    mpfi_clear(g);
    mpfi_clear(d);
    mpfi_clear(ndl);
    mpfi_clear(sv);
    mpfi_clear(f);
    mpfi_clear(cc);
}

/* 1 and *out if the interval x (clamped to [0, 1] if clamp) rounds to one
 * double; a value beyond DBL_MAX is DBL_MAX */
static int round_iv(const mpfi_t x, int clamp, double *out)
{
    mpfr_t l, r;
    mpfr_inits2(prec, l, r, (mpfr_ptr)0);
    mpfi_get_left(l, x);
    mpfi_get_right(r, x);
    if (clamp) {
        if (mpfr_sgn(l) < 0) mpfr_set_zero(l, 1);
        if (mpfr_sgn(r) < 0) mpfr_set_zero(r, 1);
        if (mpfr_cmp_ui(l, 1) > 0) mpfr_set_ui(l, 1, MPFR_RNDN);
        if (mpfr_cmp_ui(r, 1) > 0) mpfr_set_ui(r, 1, MPFR_RNDN);
    }
    double a = mpfr_get_d(l, MPFR_RNDN), b = mpfr_get_d(r, MPFR_RNDN);
    if (a > DBL_MAX) a = DBL_MAX;
    if (b > DBL_MAX) b = DBL_MAX;
    int ok = a == b && !mpfr_nan_p(l) && !mpfr_nan_p(r);
    if (!ok) {
        mpfi_mid(l, x);
        a = mpfr_get_d(l, MPFR_RNDN);
        if (clamp) a = a < 0 ? 0 : a > 1 ? 1 : a;
    }
    *out = a + 0.0;
    mpfr_clears(l, r, (mpfr_ptr)0);
    return ok;
}

/* one evaluation at prec: 1 if every value was decided */
static int eval(const struct phong_scene *s, const double p[3], double v[REF_CR_VALUES])
{
    const struct phong_camera *cam = &s->camera;
    ivec C, E, w, N, P, O, V;
    ivec *all[] = {&C, &E, &w, &N, &P, &O, &V};
    for (int i = 0; i < 7; i++)
        iv_init(all[i]);
    TMP(r);
    TMP(q);
    iv_setd(&C, s->center);
    iv_setd(&E, cam->eye);
    mpfi_set_d(r, s->radius);
    double la[3];
    for (int i = 0; i < 3; i++)
        la[i] = cam->look_at[i];
    iv_setd(&w, la);
    for (int i = 0; i < 3; i++)
        mpfi_sub(w.c[i], w.c[i], E.c[i]);
    iv_norm(&w, q, &w);
    /* P = C + r norm(p - C) */
    iv_setd(&P, p);
    for (int i = 0; i < 3; i++)
        mpfi_sub(P.c[i], P.c[i], C.c[i]);
    iv_norm(&N, q, &P);
    for (int i = 0; i < 3; i++) {
        mpfi_mul(P.c[i], N.c[i], r);
        mpfi_add(P.c[i], P.c[i], C.c[i]);
    }
    int persp = cam->projection == PHONG_PERSPECTIVE;
    if (persp) {
        for (int i = 0; i < 3; i++)
            mpfi_set(O.c[i], E.c[i]);
    } else {
        /* O = P - ((P - E).w) w */
        for (int i = 0; i < 3; i++)
            mpfi_sub(O.c[i], P.c[i], E.c[i]);
        iv_dot(q, &O, &w);
        for (int i = 0; i < 3; i++) {
            mpfi_mul(O.c[i], q, w.c[i]);
            mpfi_sub(O.c[i], P.c[i], O.c[i]);
        }
    }
    for (int i = 0; i < 3; i++)
        mpfi_sub(O.c[i], O.c[i], C.c[i]);
    iv_dot(q, &O, &O);
    mpfi_sqrt(q, q);
    mpfi_sub(q, q, r);
    mpfi_div(q, q, r); /* (|O - C| - r) / r */
    int inside = near(q, 1e-14) ? side() : !ispos(q) && mpfi_has_zero(q) <= 0;
    if (inside)
        for (int i = 0; i < 3; i++)
            mpfi_neg(N.c[i], N.c[i]);
    int viewer = 1;
    if (persp && s->local_viewer) {
        for (int i = 0; i < 3; i++)
            mpfi_sub(V.c[i], E.c[i], P.c[i]);
        iv_dot(q, &V, &V);
        mpfi_sqrt(q, q);
        if (mpfi_has_zero(q) > 0 && (!side() || !ispos(q)))
            viewer = 0; /* E = P */
        else
            for (int i = 0; i < 3; i++)
                mpfi_div(V.c[i], V.c[i], q);
    } else {
        for (int i = 0; i < 3; i++)
            mpfi_neg(V.c[i], w.c[i]);
    }
    mpfi_t T[4][3];
    for (int t = 0; t < 4; t++)
        for (int c = 0; c < 3; c++)
            mpfi_init2(T[t][c], prec);
    shade(s, &P, &N, viewer ? &V : NULL, T);
    int ok = 1;
    for (int c = 0; c < 3; c++) {
        mpfi_add(q, T[0][c], T[1][c]);
        mpfi_add(q, q, T[2][c]);
        mpfi_add(q, q, T[3][c]);
        ok &= round_iv(q, 1, &v[c]);
        for (int t = 0; t < 4; t++)
            ok &= round_iv(T[t][c], 0, &v[3 + 3 * t + c]);
    }
    for (int t = 0; t < 4; t++)
        for (int c = 0; c < 3; c++)
            mpfi_clear(T[t][c]);
    for (int i = 0; i < 7; i++)
        iv_clear(all[i]);
    mpfi_clear(r);
    mpfi_clear(q);
    return ok;
}

int ref_cr_point(const struct phong_scene *s, const double p[3], unsigned sides,
                 double v[REF_CR_VALUES])
{
    want = sides;
    for (prec = 256;; prec *= 2) {
        namb = 0;
        int ok = eval(s, p, v);
        last_prec = prec;
        if (ok) return namb;
        if (prec >= 16384) return -1;
    }
}

long ref_cr_last_prec(void) { return last_prec; }
