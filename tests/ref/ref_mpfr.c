/* ref_mpfr.c -- see ref_mpfr.h. The contract's formulas, literally, in MPFR.
 *
 * Deliberately the plain forms (no stable rewrites): the precision is chosen
 * large enough for each scene that the plain forms are exact to far beyond
 * double, which is what makes this a reference for the stable forms of src/.
 */
#include "ref_mpfr.h"

#include <math.h>
#include <mpfr.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    mpfr_t c[3];
} vec;

static mpfr_prec_t prec = 200;

static void v_init(vec *a)
{
    for (int i = 0; i < 3; i++) mpfr_init2(a->c[i], prec);
}
static void v_clear(vec *a)
{
    for (int i = 0; i < 3; i++) mpfr_clear(a->c[i]);
}
static void v_setd(vec *a, const double d[3])
{
    for (int i = 0; i < 3; i++) mpfr_set_d(a->c[i], d[i], MPFR_RNDN);
}
static void v_set(vec *a, const vec *b)
{
    for (int i = 0; i < 3; i++) mpfr_set(a->c[i], b->c[i], MPFR_RNDN);
}
static void v_sub(vec *o, const vec *a, const vec *b)
{
    for (int i = 0; i < 3; i++) mpfr_sub(o->c[i], a->c[i], b->c[i], MPFR_RNDN);
}
static void v_add(vec *o, const vec *a, const vec *b)
{
    for (int i = 0; i < 3; i++) mpfr_add(o->c[i], a->c[i], b->c[i], MPFR_RNDN);
}
static void v_scale(vec *o, const vec *a, const mpfr_t s)
{
    for (int i = 0; i < 3; i++) mpfr_mul(o->c[i], a->c[i], s, MPFR_RNDN);
}
/* o = a + s b */
static void v_axpy(vec *o, const vec *a, const mpfr_t s, const vec *b)
{
    mpfr_t t;
    mpfr_init2(t, prec);
    for (int i = 0; i < 3; i++) {
        mpfr_mul(t, s, b->c[i], MPFR_RNDN);
        mpfr_add(o->c[i], a->c[i], t, MPFR_RNDN);
    }
    mpfr_clear(t);
}
static void v_dot(mpfr_t o, const vec *a, const vec *b)
{
    mpfr_t t;
    mpfr_init2(t, prec);
    mpfr_mul(o, a->c[0], b->c[0], MPFR_RNDN);
    mpfr_mul(t, a->c[1], b->c[1], MPFR_RNDN);
    mpfr_add(o, o, t, MPFR_RNDN);
    mpfr_mul(t, a->c[2], b->c[2], MPFR_RNDN);
    mpfr_add(o, o, t, MPFR_RNDN);
    mpfr_clear(t);
}
static void v_len(mpfr_t o, const vec *a)
{
    v_dot(o, a, a);
    mpfr_sqrt(o, o, MPFR_RNDN);
}
/* o = a / |a|; returns 0 if a = 0 */
static int v_norm(vec *o, const vec *a)
{
    mpfr_t l;
    mpfr_init2(l, prec);
    v_len(l, a);
    int nz = !mpfr_zero_p(l);
    for (int i = 0; i < 3; i++) {
        if (nz) mpfr_div(o->c[i], a->c[i], l, MPFR_RNDN);
        else mpfr_set_zero(o->c[i], 1);
    }
    mpfr_clear(l);
    return nz;
}
static void v_cross(vec *o, const vec *a, const vec *b)
{
    mpfr_t t, q;
    mpfr_inits2(prec, t, q, (mpfr_ptr)0);
    vec r;
    v_init(&r);
    for (int i = 0; i < 3; i++) {
        int j = (i + 1) % 3, k = (i + 2) % 3;
        mpfr_mul(t, a->c[j], b->c[k], MPFR_RNDN);
        mpfr_mul(q, a->c[k], b->c[j], MPFR_RNDN);
        mpfr_sub(r.c[i], t, q, MPFR_RNDN);
    }
    v_set(o, &r);
    v_clear(&r);
    mpfr_clears(t, q, (mpfr_ptr)0);
}

/* The scene in MPFR. */
struct rs {
    const struct phong_scene *s;
    vec C, E, w, u, v;
    mpfr_t r, t, h, a;
    int persp, localv;
    vec *lpos, *ldir; /* per light: position; normalised direction (spot S, or -dir for directional) */
    mpfr_t *lcos;      /* per spot light: cos(cutoff) */
};

static double lg2(double x)
{
    return x > 0 ? log2(x) : 0;
}

static void choose_prec(const struct phong_scene *s)
{
    double M = 0;
    const struct phong_camera *c = &s->camera;
    for (int i = 0; i < 3; i++) {
        M = fmax(M, fabs(s->center[i]));
        M = fmax(M, fabs(c->eye[i]));
        M = fmax(M, fabs(c->look_at[i]));
    }
    for (size_t l = 0; l < s->nlights; l++)
        for (int i = 0; i < 3; i++) M = fmax(M, fabs(s->lights[l].position[i]));
    M = fmax(M, c->view_height);
    double extra = 2 * fmax(0, lg2(M / s->radius));
    double t = tan(c->fov * M_PI / 360);
    extra += fmax(0, -lg2(t));
    double p = 200 + extra;
    if (p > 4000) p = 4000;
    prec = (mpfr_prec_t)p;
}

static void rs_init(struct rs *x, const struct phong_scene *s)
{
    choose_prec(s);
    memset(x, 0, sizeof *x);
    x->s = s;
    v_init(&x->C);
    v_init(&x->E);
    v_init(&x->w);
    v_init(&x->u);
    v_init(&x->v);
    mpfr_inits2(prec, x->r, x->t, x->h, x->a, (mpfr_ptr)0);
    v_setd(&x->C, s->center);
    v_setd(&x->E, s->camera.eye);
    mpfr_set_d(x->r, s->radius, MPFR_RNDN);
    vec la, up;
    v_init(&la);
    v_init(&up);
    v_setd(&la, s->camera.look_at);
    v_setd(&up, s->camera.up);
    v_sub(&la, &la, &x->E);
    v_norm(&x->w, &la);
    v_cross(&x->u, &x->w, &up);
    v_norm(&x->u, &x->u);
    v_cross(&x->v, &x->u, &x->w);
    v_clear(&la);
    v_clear(&up);
    mpfr_t pi;
    mpfr_init2(pi, prec);
    mpfr_const_pi(pi, MPFR_RNDN);
    mpfr_set_d(x->t, s->camera.fov, MPFR_RNDN);
    mpfr_mul(x->t, x->t, pi, MPFR_RNDN);
    mpfr_div_ui(x->t, x->t, 360, MPFR_RNDN);
    mpfr_tan(x->t, x->t, MPFR_RNDN);
    mpfr_set_d(x->h, s->camera.view_height, MPFR_RNDN);
    mpfr_div_ui(x->h, x->h, 2, MPFR_RNDN);
    mpfr_set_ui(x->a, s->image.width, MPFR_RNDN);
    mpfr_div_ui(x->a, x->a, s->image.height, MPFR_RNDN);
    x->persp = s->camera.projection == PHONG_PERSPECTIVE;
    x->localv = x->persp && s->local_viewer;
    size_t n = s->nlights ? s->nlights : 1;
    x->lpos = calloc(n, sizeof(vec));
    x->ldir = calloc(n, sizeof(vec));
    x->lcos = calloc(n, sizeof(mpfr_t));
    for (size_t l = 0; l < s->nlights; l++) {
        const struct phong_light *L = &s->lights[l];
        v_init(&x->lpos[l]);
        v_init(&x->ldir[l]);
        mpfr_init2(x->lcos[l], prec);
        v_setd(&x->lpos[l], L->position);
        v_setd(&x->ldir[l], L->direction);
        v_norm(&x->ldir[l], &x->ldir[l]);
        if (L->type == PHONG_LIGHT_DIRECTIONAL)
            for (int i = 0; i < 3; i++) mpfr_neg(x->ldir[l].c[i], x->ldir[l].c[i], MPFR_RNDN);
        if (L->cutoff == 90) {
            mpfr_set_zero(x->lcos[l], 1); /* cos(90 deg) is exactly 0 */
        } else {
            mpfr_set_d(x->lcos[l], L->cutoff, MPFR_RNDN);
            mpfr_mul(x->lcos[l], x->lcos[l], pi, MPFR_RNDN);
            mpfr_div_ui(x->lcos[l], x->lcos[l], 180, MPFR_RNDN);
            mpfr_cos(x->lcos[l], x->lcos[l], MPFR_RNDN);
        }
    }
    mpfr_clear(pi);
}

static void rs_clear(struct rs *x)
{
    for (size_t l = 0; l < x->s->nlights; l++) {
        v_clear(&x->lpos[l]);
        v_clear(&x->ldir[l]);
        mpfr_clear(x->lcos[l]);
    }
    free(x->lpos);
    free(x->ldir);
    free(x->lcos);
    v_clear(&x->C);
    v_clear(&x->E);
    v_clear(&x->w);
    v_clear(&x->u);
    v_clear(&x->v);
    mpfr_clears(x->r, x->t, x->h, x->a, (mpfr_ptr)0);
}

/* x^e with x^0 = 1 for every x >= 0 */
static void powe(mpfr_t o, const mpfr_t xb, double e)
{
    if (e == 0) {
        mpfr_set_ui(o, 1, MPFR_RNDN);
        return;
    }
    mpfr_t ee;
    mpfr_init2(ee, prec);
    mpfr_set_d(ee, e, MPFR_RNDN);
    mpfr_pow(o, xb, ee, MPFR_RNDN);
    mpfr_clear(ee);
}

/* Discontinuity distances seen while shading, for ref_pixel_ambiguous and
 * ref_last_exempt; pow_exempt: a power 0 < e < 1 of a base below 1e-5. */
static double min_disc;
static int pow_exempt, last_exempt;

static void note_pow(const mpfr_t base, double e)
{
    if (e > 0 && e < 1 && mpfr_cmp_d(base, 1e-5) < 0) pow_exempt = 1;
}

/* The contract's I at P with normal N, viewer V: terms[4][3] (emission,
 * ambient, diffuse, specular), in MPFR. V NULL: there is no viewer direction
 * (the eye at P, 1.1), so no light has a specular term. */
static void shade(const struct rs *x, const vec *P, const vec *N, const vec *V, mpfr_t T[4][3])
{
    const struct phong_scene *s = x->s;
    const struct phong_material *m = &s->material;
    mpfr_t k, tmp, ndl, att, spot, d, sv, f;
    mpfr_inits2(prec, k, tmp, ndl, att, spot, d, sv, f, (mpfr_ptr)0);
    vec L, R, H;
    v_init(&L);
    v_init(&R);
    v_init(&H);
    for (int c = 0; c < 3; c++) {
        mpfr_set_d(T[0][c], m->emission[c], MPFR_RNDN);
        for (int t = 1; t < 4; t++) mpfr_set_zero(T[t][c], 1);
    }
    for (size_t l = 0; l < s->nlights; l++) {
        const struct phong_light *Lt = &s->lights[l];
        if (Lt->type == PHONG_LIGHT_AMBIENT) {
            for (int c = 0; c < 3; c++) {
                mpfr_set_d(k, m->ambient[c], MPFR_RNDN);
                mpfr_mul_d(k, k, Lt->color[c], MPFR_RNDN);
                mpfr_add(T[1][c], T[1][c], k, MPFR_RNDN);
            }
            continue;
        }
        mpfr_set_ui(att, 1, MPFR_RNDN);
        mpfr_set_ui(spot, 1, MPFR_RNDN);
        if (Lt->type == PHONG_LIGHT_DIRECTIONAL) {
            v_set(&L, &x->ldir[l]);
        } else {
            v_sub(&L, &x->lpos[l], P);
            v_len(d, &L);
            if (mpfr_zero_p(d)) continue; /* a light at d = 0 contributes nothing */
            for (int i = 0; i < 3; i++) mpfr_div(L.c[i], L.c[i], d, MPFR_RNDN);
            /* att = 1 / (kc + kl d + kq d^2) */
            mpfr_set_d(tmp, Lt->attenuation[2], MPFR_RNDN);
            mpfr_mul(tmp, tmp, d, MPFR_RNDN);
            mpfr_add_d(tmp, tmp, Lt->attenuation[1], MPFR_RNDN);
            mpfr_mul(tmp, tmp, d, MPFR_RNDN);
            mpfr_add_d(tmp, tmp, Lt->attenuation[0], MPFR_RNDN);
            mpfr_ui_div(att, 1, tmp, MPFR_RNDN);
            if (Lt->type == PHONG_LIGHT_SPOT && Lt->cutoff != 180) {
                v_dot(f, &L, &x->ldir[l]);
                mpfr_neg(f, f, MPFR_RNDN); /* c = -L.S */
                mpfr_sub(tmp, f, x->lcos[l], MPFR_RNDN);
                min_disc = fmin(min_disc, fabs(mpfr_get_d(tmp, MPFR_RNDN)));
                if (mpfr_cmp(f, x->lcos[l]) < 0) continue;
                note_pow(f, Lt->exponent);
                powe(spot, f, Lt->exponent);
            }
        }
        v_dot(ndl, N, &L);
        int lit = mpfr_sgn(ndl) > 0;
        int has_spec = 0;
        for (int c = 0; c < 3; c++) has_spec |= m->specular[c] != 0 && Lt->specular[c] != 0;
        if (has_spec) min_disc = fmin(min_disc, fabs(mpfr_get_d(ndl, MPFR_RNDN)));
        /* the spec power s^n */
        mpfr_set_zero(sv, 1);
        if (lit && V) {
            if (s->specular_model == PHONG_MODEL_PHONG) {
                mpfr_mul_ui(tmp, ndl, 2, MPFR_RNDN);
                v_scale(&R, N, tmp);
                v_sub(&R, &R, &L);
                v_dot(f, &R, V);
            } else {
                v_add(&H, &L, V);
                v_len(tmp, &H);
                if (has_spec) min_disc = fmin(min_disc, mpfr_get_d(tmp, MPFR_RNDN));
                if (v_norm(&H, &H)) v_dot(f, N, &H);
                else mpfr_set_zero(f, 1);
            }
            if (mpfr_sgn(f) < 0) mpfr_set_zero(f, 1);
            if (has_spec) note_pow(f, m->shininess);
            powe(sv, f, m->shininess);
        }
        for (int c = 0; c < 3; c++) {
            /* att * spot * (ka La + kd Ld max(0, ndl) + ks Ls s^n) */
            mpfr_mul(f, att, spot, MPFR_RNDN);
            mpfr_set_d(k, m->ambient[c], MPFR_RNDN);
            mpfr_mul_d(k, k, Lt->ambient[c], MPFR_RNDN);
            mpfr_mul(k, k, f, MPFR_RNDN);
            mpfr_add(T[1][c], T[1][c], k, MPFR_RNDN);
            if (lit) {
                mpfr_set_d(k, m->diffuse[c], MPFR_RNDN);
                mpfr_mul_d(k, k, Lt->diffuse[c], MPFR_RNDN);
                mpfr_mul(k, k, ndl, MPFR_RNDN);
                mpfr_mul(k, k, f, MPFR_RNDN);
                mpfr_add(T[2][c], T[2][c], k, MPFR_RNDN);
                mpfr_set_d(k, m->specular[c], MPFR_RNDN);
                mpfr_mul_d(k, k, Lt->specular[c], MPFR_RNDN);
                mpfr_mul(k, k, sv, MPFR_RNDN);
                mpfr_mul(k, k, f, MPFR_RNDN);
                mpfr_add(T[3][c], T[3][c], k, MPFR_RNDN);
            }
        }
    }
    v_clear(&L);
    v_clear(&R);
    v_clear(&H);
    mpfr_clears(k, tmp, ndl, att, spot, d, sv, f, (mpfr_ptr)0);
}

static void terms_init(mpfr_t T[4][3])
{
    for (int t = 0; t < 4; t++)
        for (int c = 0; c < 3; c++) mpfr_init2(T[t][c], prec);
}
static void terms_clear(mpfr_t T[4][3])
{
    for (int t = 0; t < 4; t++)
        for (int c = 0; c < 3; c++) mpfr_clear(T[t][c]);
}

/* The term an image shows (ref_render_term): 0 = I, 1 + t = term t alone. */
static int term_shown;
/* ref_render_linear: the samples' values unclamped */
static int unclamped;

/* clamp(sum of terms) into o, or clamp(the shown term) */
static void intensity(mpfr_t o, mpfr_t T[4][3], int c)
{
    if (term_shown) {
        mpfr_set(o, T[term_shown - 1][c], MPFR_RNDN);
    } else {
        mpfr_add(o, T[0][c], T[1][c], MPFR_RNDN);
        mpfr_add(o, o, T[2][c], MPFR_RNDN);
        mpfr_add(o, o, T[3][c], MPFR_RNDN);
    }
    if (unclamped) return;
    if (mpfr_cmp_ui(o, 1) > 0) mpfr_set_ui(o, 1, MPFR_RNDN);
    if (mpfr_sgn(o) < 0) mpfr_set_zero(o, 1);
}

void ref_shade_point(const struct phong_scene *s, const double p[3], double rgb[3], double terms[4][3])
{
    struct rs x;
    rs_init(&x, s);
    vec P, N, V, O, tv;
    v_init(&P);
    v_init(&N);
    v_init(&V);
    v_init(&O);
    v_init(&tv);
    mpfr_t q;
    mpfr_init2(q, prec);
    v_setd(&P, p);
    v_sub(&P, &P, &x.C);
    v_norm(&N, &P); /* N0 */
    v_scale(&P, &N, x.r);
    v_add(&P, &P, &x.C); /* P = C + r norm(p - C) */
    /* O: E, or the foot of P on the eye plane P - ((P - E).w) w */
    if (x.persp) {
        v_set(&O, &x.E);
    } else {
        v_sub(&tv, &P, &x.E);
        v_dot(q, &tv, &x.w);
        mpfr_neg(q, q, MPFR_RNDN);
        v_axpy(&O, &P, q, &x.w);
    }
    v_sub(&tv, &O, &x.C);
    v_len(q, &tv);
    min_disc = HUGE_VAL;
    pow_exempt = 0;
    {
        mpfr_t od;
        mpfr_init2(od, prec);
        mpfr_sub(od, q, x.r, MPFR_RNDN);
        mpfr_div(od, od, x.r, MPFR_RNDN);
        min_disc = fabs(mpfr_get_d(od, MPFR_RNDN));
        mpfr_clear(od);
    }
    if (mpfr_cmp(q, x.r) < 0)
        for (int i = 0; i < 3; i++) mpfr_neg(N.c[i], N.c[i], MPFR_RNDN);
    int viewer = 1;
    if (x.localv) {
        v_sub(&V, &x.E, &P);
        viewer = v_norm(&V, &V); /* 0: E = P, V undefined */
    } else {
        for (int i = 0; i < 3; i++) mpfr_neg(V.c[i], x.w.c[i], MPFR_RNDN);
    }
    mpfr_t T[4][3];
    terms_init(T);
    shade(&x, &P, &N, viewer ? &V : NULL, T);
    last_exempt = pow_exempt || min_disc <= 1e-14;
    for (int c = 0; c < 3; c++) {
        intensity(q, T, c);
        rgb[c] = mpfr_get_d(q, MPFR_RNDN);
        if (terms)
            for (int t = 0; t < 4; t++) terms[t][c] = mpfr_get_d(T[t][c], MPFR_RNDN);
    }
    terms_clear(T);
    mpfr_clear(q);
    v_clear(&P);
    v_clear(&N);
    v_clear(&V);
    v_clear(&O);
    v_clear(&tv);
    rs_clear(&x);
}

/* The ray of pixel (i, j), sample (p, q): origin O and unit direction D. */
static void ray(const struct rs *x, uint32_t i, uint32_t j, uint32_t p, uint32_t q, vec *O, vec *D)
{
    const struct phong_image *im = &x->s->image;
    mpfr_t xs, ys, t;
    mpfr_inits2(prec, xs, ys, t, (mpfr_ptr)0);
    /* x = 2 (i + (p + 0.5) / k) / width - 1 = (2 k i + 2 p + 1) / (k width) - 1 */
    mpfr_set_ui(xs, 2 * im->samples * i + 2 * p + 1, MPFR_RNDN);
    mpfr_div_ui(xs, xs, im->samples, MPFR_RNDN);
    mpfr_div_ui(xs, xs, im->width, MPFR_RNDN);
    mpfr_sub_ui(xs, xs, 1, MPFR_RNDN);
    mpfr_set_ui(ys, 2 * im->samples * j + 2 * q + 1, MPFR_RNDN);
    mpfr_div_ui(ys, ys, im->samples, MPFR_RNDN);
    mpfr_div_ui(ys, ys, im->height, MPFR_RNDN);
    mpfr_ui_sub(ys, 1, ys, MPFR_RNDN);
    mpfr_mul(xs, xs, x->a, MPFR_RNDN);
    if (x->persp) {
        mpfr_mul(xs, xs, x->t, MPFR_RNDN);
        mpfr_mul(ys, ys, x->t, MPFR_RNDN);
        v_set(O, &x->E);
        v_axpy(D, &x->w, xs, &x->u);
        v_axpy(D, D, ys, &x->v);
        v_norm(D, D);
    } else {
        mpfr_mul(xs, xs, x->h, MPFR_RNDN);
        mpfr_mul(ys, ys, x->h, MPFR_RNDN);
        v_axpy(O, &x->E, xs, &x->u);
        v_axpy(O, O, ys, &x->v);
        v_set(D, &x->w);
    }
    mpfr_clears(xs, ys, t, (mpfr_ptr)0);
}

/* One sample: 1 and the clamped colour on a hit, else 0. silh receives
 * | |perpendicular distance| - r | / r. */
static int sample(const struct rs *x, uint32_t i, uint32_t j, uint32_t p, uint32_t q, mpfr_t col[3],
                  double *silh)
{
    vec O, D, f, P, N, V;
    v_init(&O);
    v_init(&D);
    v_init(&f);
    v_init(&P);
    v_init(&N);
    v_init(&V);
    mpfr_t b, cc, disc, t1, t2, tt;
    mpfr_inits2(prec, b, cc, disc, t1, t2, tt, (mpfr_ptr)0);
    ray(x, i, j, p, q, &O, &D);
    /* |O + t D - C|^2 = r^2: t^2 + 2 b t + cc = 0, b = f.D, cc = f.f - r^2 */
    v_sub(&f, &O, &x->C);
    v_dot(b, &f, &D);
    v_dot(cc, &f, &f);
    mpfr_sqr(tt, x->r, MPFR_RNDN);
    mpfr_sub(cc, cc, tt, MPFR_RNDN);
    mpfr_sqr(disc, b, MPFR_RNDN);
    mpfr_sub(disc, disc, cc, MPFR_RNDN);
    if (silh) {
        /* perpendicular distance^2 = r^2 - disc */
        mpfr_sub(t1, tt, disc, MPFR_RNDN);
        if (mpfr_sgn(t1) < 0) mpfr_set_zero(t1, 1);
        mpfr_sqrt(t1, t1, MPFR_RNDN);
        mpfr_sub(t1, t1, x->r, MPFR_RNDN);
        mpfr_div(t1, t1, x->r, MPFR_RNDN);
        *silh = fabs(mpfr_get_d(t1, MPFR_RNDN));
    }
    int hit = 0;
    if (mpfr_sgn(disc) >= 0) {
        mpfr_sqrt(disc, disc, MPFR_RNDN);
        mpfr_neg(t1, b, MPFR_RNDN);
        mpfr_sub(t1, t1, disc, MPFR_RNDN);
        mpfr_neg(t2, b, MPFR_RNDN);
        mpfr_add(t2, t2, disc, MPFR_RNDN);
        if (mpfr_sgn(t1) > 0) {
            hit = 1;
            mpfr_set(tt, t1, MPFR_RNDN);
        } else if (mpfr_sgn(t2) > 0) {
            hit = 1;
            mpfr_set(tt, t2, MPFR_RNDN);
        }
    }
    if (hit) {
        v_axpy(&P, &O, tt, &D);
        v_sub(&N, &P, &x->C);
        v_norm(&N, &N);
        /* inside: |O - C| < r, i.e. cc < 0 */
        if (mpfr_sgn(cc) < 0)
            for (int k = 0; k < 3; k++) mpfr_neg(N.c[k], N.c[k], MPFR_RNDN);
        if (x->localv) {
            v_sub(&V, &x->E, &P);
            v_norm(&V, &V);
        } else {
            for (int k = 0; k < 3; k++) mpfr_neg(V.c[k], x->w.c[k], MPFR_RNDN);
        }
        mpfr_t T[4][3];
        terms_init(T);
        shade(x, &P, &N, &V, T);
        for (int c = 0; c < 3; c++) intensity(col[c], T, c);
        terms_clear(T);
    }
    mpfr_clears(b, cc, disc, t1, t2, tt, (mpfr_ptr)0);
    v_clear(&O);
    v_clear(&D);
    v_clear(&f);
    v_clear(&P);
    v_clear(&N);
    v_clear(&V);
    return hit;
}

/* sRGB (IEC 61966-2-1) of v in [0, 1], in place */
static void srgb(mpfr_t v)
{
    mpfr_t br, e;
    mpfr_inits2(prec, br, e, (mpfr_ptr)0);
    mpfr_set_str(br, "0.0031308", 10, MPFR_RNDN);
    if (mpfr_cmp(v, br) <= 0) {
        mpfr_set_str(e, "12.92", 10, MPFR_RNDN);
        mpfr_mul(v, v, e, MPFR_RNDN);
    } else {
        mpfr_set_ui(e, 5, MPFR_RNDN);
        mpfr_div_ui(e, e, 12, MPFR_RNDN); /* 1 / 2.4 */
        mpfr_pow(v, v, e, MPFR_RNDN);
        mpfr_set_str(e, "1.055", 10, MPFR_RNDN);
        mpfr_mul(v, v, e, MPFR_RNDN);
        mpfr_set_str(e, "0.055", 10, MPFR_RNDN);
        mpfr_sub(v, v, e, MPFR_RNDN);
    }
    mpfr_clears(br, e, (mpfr_ptr)0);
}

/* The pixel's channel values (after sRGB when asked) in val[0..3], alpha in val[3]. */
static void pixel_values(const struct rs *x, uint32_t i, uint32_t j, mpfr_t val[4])
{
    const struct phong_image *im = &x->s->image;
    uint32_t k = im->samples;
    mpfr_t col[3], sum[3], bg[3];
    for (int c = 0; c < 3; c++) {
        mpfr_inits2(prec, col[c], sum[c], bg[c], (mpfr_ptr)0);
        mpfr_set_zero(sum[c], 1);
        double b = im->background[c];
        mpfr_set_d(bg[c], b < 0 ? 0 : b > 1 ? 1 : b, MPFR_RNDN);
    }
    unsigned nhit = 0;
    for (uint32_t q = 0; q < k; q++)
        for (uint32_t p = 0; p < k; p++) {
            if (sample(x, i, j, p, q, col, NULL)) {
                nhit++;
                for (int c = 0; c < 3; c++) mpfr_add(sum[c], sum[c], col[c], MPFR_RNDN);
            } else if (!im->alpha) {
                for (int c = 0; c < 3; c++) mpfr_add(sum[c], sum[c], bg[c], MPFR_RNDN);
            }
        }
    for (int c = 0; c < 3; c++) {
        if (im->alpha) {
            if (nhit) mpfr_div_ui(val[c], sum[c], nhit, MPFR_RNDN);
            else mpfr_set(val[c], bg[c], MPFR_RNDN);
        } else {
            mpfr_div_ui(val[c], sum[c], k * k, MPFR_RNDN);
        }
        if (im->encoding == PHONG_ENCODING_SRGB) srgb(val[c]);
        mpfr_clears(col[c], sum[c], bg[c], (mpfr_ptr)0);
    }
    mpfr_set_ui(val[3], nhit, MPFR_RNDN);
    mpfr_div_ui(val[3], val[3], k * k, MPFR_RNDN);
}

/* round(v * (2^bits - 1)), half up, of the exact product */
static uint32_t quant(const mpfr_t v, unsigned bits)
{
    mpfr_t t;
    mpfr_init2(t, prec + 32);
    mpfr_mul_ui(t, v, bits == 16 ? 65535 : 255, MPFR_RNDN);
    mpfr_add_d(t, t, 0.5, MPFR_RNDN);
    mpfr_floor(t, t);
    uint32_t r = (uint32_t)mpfr_get_ui(t, MPFR_RNDN);
    mpfr_clear(t);
    return r;
}

void ref_render(const struct phong_scene *s, void *out)
{
    struct rs x;
    rs_init(&x, s);
    const struct phong_image *im = &s->image;
    unsigned ch = im->alpha ? 4 : 3;
    mpfr_t val[4];
    for (int c = 0; c < 4; c++) mpfr_init2(val[c], prec);
    size_t n = 0;
    for (uint32_t j = im->region[1]; j < im->region[1] + im->region[3]; j++)
        for (uint32_t i = im->region[0]; i < im->region[0] + im->region[2]; i++) {
            pixel_values(&x, i, j, val);
            for (unsigned c = 0; c < ch; c++) {
                uint32_t qv = quant(val[c], im->bit_depth);
                if (im->bit_depth == 8) ((uint8_t *)out)[n++] = (uint8_t)qv;
                else ((uint16_t *)out)[n++] = (uint16_t)qv;
            }
        }
    for (int c = 0; c < 4; c++) mpfr_clear(val[c]);
    rs_clear(&x);
}

double ref_pixel_value(const struct phong_scene *s, uint32_t i, uint32_t j, int channel)
{
    struct rs x;
    rs_init(&x, s);
    mpfr_t val[4];
    for (int c = 0; c < 4; c++) mpfr_init2(val[c], prec);
    pixel_values(&x, i, j, val);
    double r = mpfr_get_d(val[channel], MPFR_RNDN);
    for (int c = 0; c < 4; c++) mpfr_clear(val[c]);
    rs_clear(&x);
    return r;
}

static int pixel_check(const struct phong_scene *s, uint32_t i, uint32_t j, double tol, int disc)
{
    struct rs x;
    rs_init(&x, s);
    uint32_t k = s->image.samples;
    int near = 0;
    mpfr_t col[3];
    for (int c = 0; c < 3; c++) mpfr_init2(col[c], prec);
    for (uint32_t q = 0; q < k && !near; q++)
        for (uint32_t p = 0; p < k && !near; p++) {
            double silh = 1;
            min_disc = HUGE_VAL;
            int hit = sample(&x, i, j, p, q, disc ? col : col, &silh);
            if (silh <= 1e-6) near = 1;
            if (disc && hit && min_disc <= tol) near = 1;
        }
    for (int c = 0; c < 3; c++) mpfr_clear(col[c]);
    rs_clear(&x);
    return near;
}

int ref_pixel_near_silhouette(const struct phong_scene *s, uint32_t i, uint32_t j)
{
    return pixel_check(s, i, j, 0, 0);
}

int ref_pixel_ambiguous(const struct phong_scene *s, uint32_t i, uint32_t j, double tol)
{
    return pixel_check(s, i, j, tol, 1);
}

int ref_last_exempt(void)
{
    return last_exempt;
}

void ref_render_term(const struct phong_scene *s, int term, void *out)
{
    term_shown = term;
    ref_render(s, out);
    term_shown = 0;
}

/* v >= 0 rounded to binary16 (round to nearest, ties to even), as bits */
static uint16_t mp_half(const mpfr_t v)
{
    if (mpfr_cmp_d(v, 65520.0) >= 0) return 0x7c00; /* from the midpoint above 65504 on: inf */
    mpfr_t t;
    mpfr_init2(t, mpfr_get_prec(v) + 64);
    uint16_t h;
    if (mpfr_cmp_d(v, 0x1p-14) < 0) {
        /* subnormal: the nearest multiple of 2^-24 (1024 of them is the
         * smallest normal, whose bits are 0x0400 too) */
        mpfr_mul_2si(t, v, 24, MPFR_RNDN);
        mpfr_rint(t, t, MPFR_RNDN);
        h = (uint16_t)mpfr_get_ui(t, MPFR_RNDN);
    } else {
        mpfr_set(t, v, MPFR_RNDN);
        mpfr_prec_round(t, 11, MPFR_RNDN);
        mpfr_exp_t e = mpfr_get_exp(t); /* t = m 2^e, m in [0.5, 1) */
        mpfr_mul_2si(t, t, 11 - (long)e, MPFR_RNDN); /* the 11-bit integer significand */
        unsigned long q = mpfr_get_ui(t, MPFR_RNDN);
        h = (uint16_t)((unsigned long)(e - 1 + 15) << 10 | (q - 1024));
    }
    mpfr_clear(t);
    return h;
}

void ref_render_linear(const struct phong_scene *s, int term, unsigned bits, void *out)
{
    term_shown = term;
    unclamped = 1;
    struct rs x;
    rs_init(&x, s);
    const struct phong_image *im = &s->image;
    unsigned ch = im->alpha ? 4 : 3;
    uint32_t k = im->samples;
    mpfr_t col[3], sum[3], val;
    for (int c = 0; c < 3; c++) mpfr_inits2(prec, col[c], sum[c], (mpfr_ptr)0);
    mpfr_init2(val, prec);
    size_t n = 0;
    for (uint32_t j = im->region[1]; j < im->region[1] + im->region[3]; j++)
        for (uint32_t i = im->region[0]; i < im->region[0] + im->region[2]; i++) {
            unsigned nhit = 0;
            for (int c = 0; c < 3; c++) mpfr_set_zero(sum[c], 1);
            for (uint32_t q = 0; q < k; q++)
                for (uint32_t p = 0; p < k; p++) {
                    if (sample(&x, i, j, p, q, col, NULL)) {
                        nhit++;
                        for (int c = 0; c < 3; c++) mpfr_add(sum[c], sum[c], col[c], MPFR_RNDN);
                    } else if (!im->alpha) {
                        /* a miss is the background, unclamped; with alpha 0 */
                        for (int c = 0; c < 3; c++) mpfr_add_d(sum[c], sum[c], im->background[c], MPFR_RNDN);
                    }
                }
            for (unsigned c = 0; c < ch; c++) {
                if (c < 3) mpfr_div_ui(val, sum[c], k * k, MPFR_RNDN);
                else {
                    mpfr_set_ui(val, nhit, MPFR_RNDN);
                    mpfr_div_ui(val, val, k * k, MPFR_RNDN);
                }
                if (bits == 16) ((uint16_t *)out)[n++] = mp_half(val);
                else ((float *)out)[n++] = mpfr_get_flt(val, MPFR_RNDN);
            }
        }
    for (int c = 0; c < 3; c++) mpfr_clears(col[c], sum[c], (mpfr_ptr)0);
    mpfr_clear(val);
    rs_clear(&x);
    unclamped = 0;
    term_shown = 0;
}

uint16_t ref_half(double v)
{
    mpfr_t t;
    mpfr_init2(t, 64);
    mpfr_set_d(t, v, MPFR_RNDN);
    uint16_t h = mp_half(t);
    mpfr_clear(t);
    return h;
}
