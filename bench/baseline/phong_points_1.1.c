/* phong_points.c -- phong_shade_points: the contract's intensities at given
 * points, in long double.
 *
 * Why not double: the points bound is relative (1e-12 max(1, |v|)) for every
 * valid scene, and some of the contract's quantities are ill-conditioned in
 * ways no rewriting removes: s^n with s small and a huge specular colour has
 * relative condition n / s (the rounding of N, L and V alone is 1e-16 in s),
 * N . H near L + V = 0, ndl at a grazing light with a huge diffuse colour. On
 * x86-64 long double carries 64 bits (11 more than double), which moves all
 * of these 2000 times further away; the stable forms of phong_shade.c (1 - s
 * from |R - V|^2 / 2, exp(n log1p(-(1 - s)))) are kept as well. This is the points
 * path only: an image needs ~1e-9, which double meets with the stable forms.
 */
#include "phong.h"
#include "core/phong_shade.h"

#include <float.h>
#include <math.h>
#include <string.h>

typedef long double real;

/* long double with at least twice double's exponent range (x86-64's 80-bit
 * format): products of a few doubles never overflow */
#define WIDE_LDBL (LDBL_MAX_EXP > 2 * DBL_MAX_EXP)

static real dotl(const real a[3], const real b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* x / |x| and |x|. The squares of doubles (1e-616 ... 1e616) are well
 * inside long double's range on x86-64, so no scaling is needed there; where
 * long double is double (some ABIs), scale by the largest component. */
static real normalizel(const real x[3], real out[3])
{
#if WIDE_LDBL
    real l = sqrtl(dotl(x, x));
    if (l == 0) {
        out[0] = out[1] = out[2] = 0;
        return 0;
    }
    real il = 1 / l;
    for (int c = 0; c < 3; c++) out[c] = x[c] * il;
    return l;
#else
    real m = fmaxl(fabsl(x[0]), fmaxl(fabsl(x[1]), fabsl(x[2])));
    if (m == 0) {
        out[0] = out[1] = out[2] = 0;
        return 0;
    }
    real y[3] = {x[0] / m, x[1] / m, x[2] / m};
    real l = sqrtl(dotl(y, y));
    for (int c = 0; c < 3; c++) out[c] = y[c] / l;
    return l * m;
#endif
}

/* The binary powering of x^n, n an integer in [2, POW_INT_MAX]: each of the
 * at most 2 log2(n) products rounds once (2^-64 relative), and the errors of
 * the k-th power add up to at most (n - 1) 2^-64 relative; the rounding of
 * x = 1 - omx itself (2^-64 of x) is amplified n times. For n <= 65536 both
 * stay below 7.2e-15 relative, under 1 % of the points bound (1e-12), and
 * the loop costs a few multiplications instead of expl and log1pl. Below
 * LDBL_MIN / LDBL_EPSILON (3e-4913 on x86-64) a power is flushed to 0. */
#define POW_INT_MAX 65536

static real ipowl(real x, uint32_t n)
{
    int top = 31;
    while (!(n >> top & 1u)) top--;
    real a = x;
    for (int bit = top - 1; bit >= 0; bit--) {
        a *= a;
        if (n >> bit & 1u) a *= x;
        if (a < LDBL_MIN / LDBL_EPSILON) return 0; /* no subnormal products */
    }
    return a;
}

/* x^n from omx = 1 - x: x^0 = 1 for every x >= 0, 0^n = 0 for n > 0 */
static real pow1ml(real omx, real n)
{
    if (n == 0) return 1;
    if (omx >= 1) return 0;
    if (omx <= 0) return 1;
    if (n == 1) return 1 - omx;
    if (n <= POW_INT_MAX && n == floorl(n)) return ipowl(1 - omx, (uint32_t)n);
    return expl(n * log1pl(-omx));
}

#if !WIDE_LDBL
/* k * l * f / den without inf meeting 0 (f in [0, 1], den >= 0) */
static real contribl(real k, real l, real f, real den)
{
    if (k == 0 || l == 0 || f == 0) return 0;
    return k * ((l * f) / den);
}
#endif

/* a light's per-scene constants */
struct llight {
    const struct phong_light *src;
    real L[3];   /* directional: norm(-direction) */
    real pos[3]; /* position - C */
    real S[3], cosc;
    bool spec;
    real kc, kl, kq;
    real kla[3], kld[3], kls[3]; /* material x light colour, per term and channel */
    bool has_a, has_d;
    bool active; /* some k L nonzero */
};

static void llight_init(const struct phong_scene *s, const struct phong_light *src, struct llight *o)
{
    memset(o, 0, sizeof *o);
    o->src = src;
    const struct phong_material *m = &s->material;
    o->spec = false;
    for (int c = 0; c < 3; c++) {
        o->spec = o->spec || (m->specular[c] != 0 && src->specular[c] != 0);
        o->pos[c] = (real)src->position[c] - (real)s->center[c];
        o->kla[c] = (real)m->ambient[c] * (real)src->ambient[c];
        o->kld[c] = (real)m->diffuse[c] * (real)src->diffuse[c];
        o->kls[c] = (real)m->specular[c] * (real)src->specular[c];
        if (o->kla[c] != 0) o->has_a = true;
        if (o->kld[c] != 0) o->has_d = true;
    }
    o->active = !WIDE_LDBL || o->has_a || o->has_d || o->spec;
    o->kc = (real)src->attenuation[0];
    o->kl = (real)src->attenuation[1];
    o->kq = (real)src->attenuation[2];
    real nd[3] = {-(real)src->direction[0], -(real)src->direction[1], -(real)src->direction[2]};
    normalizel(nd, o->L);
    real dir[3] = {(real)src->direction[0], (real)src->direction[1], (real)src->direction[2]};
    normalizel(dir, o->S);
    /* cos(90 deg) is exactly 0 */
    o->cosc = src->cutoff == 90 ? 0
              : src->cutoff == 0 ? 1
                                 : cosl((real)src->cutoff * (3.14159265358979323846264338327950288L / 180));
}

struct lctx {
    const struct phong_scene *s;
    real r, Ep[3], w[3], Vinf[3];
    bool persp, localv, eye_inside, blinn;
    real shin;
};

static void light_at(const struct lctx *x, const struct llight *ll, const real P[3], const real N[3],
                     const real V[3], real acc[3][3])
{
    const struct phong_material *m = &x->s->material;
    const struct phong_light *src = ll->src;
    real L[3], den = 1, spot = 1;
    if (src->type == PHONG_LIGHT_DIRECTIONAL) {
        memcpy(L, ll->L, sizeof L);
    } else {
        real Lv[3];
        for (int c = 0; c < 3; c++) Lv[c] = ll->pos[c] - P[c];
        real d = normalizel(Lv, L);
        if (d == 0) return; /* a light at d = 0 contributes nothing */
        den = ll->kc + ll->kl * d + ll->kq * d * d;
        if (src->type == PHONG_LIGHT_SPOT && src->cutoff != 180) {
            real c = -dotl(L, ll->S);
            if (c < ll->cosc) return;
            if (src->exponent != 0) {
                real ls[3] = {L[0] + ll->S[0], L[1] + ll->S[1], L[2] + ll->S[2]};
                spot = pow1ml(dotl(ls, ls) / 2, (real)src->exponent); /* 1 - c = |L + S|^2 / 2 */
                if (spot == 0) return;
            }
        }
    }
#if WIDE_LDBL
    /* g = att * spot once, then (k L) g per channel: one division per light,
     * not one per term and channel. In x86-64's long double nothing here can
     * overflow (k L <= 1e617; den, a sum of double-range terms times d and
     * d^2, is above 1e-1300 when positive; the range ends at 1e4932), so 0 never meets inf; each reordering is one more
     * rounding of 2^-64, 1e-7 of the points bound. */
    (void)m;
    real g = spot / den;
    if (ll->has_a)
        for (int c = 0; c < 3; c++) acc[0][c] += ll->kla[c] * g;
    real ndl = dotl(N, L);
    if (!(ndl > 0)) return; /* no diffuse, and no specular leak behind the surface */
    if (ndl > 1) ndl = 1;
    if (ll->has_d) {
        real fd = ndl * g;
        for (int c = 0; c < 3; c++) acc[1][c] += ll->kld[c] * fd;
    }
#else
    for (int c = 0; c < 3; c++) acc[0][c] += contribl((real)m->ambient[c], (real)src->ambient[c], spot, den);
    real ndl = dotl(N, L);
    if (!(ndl > 0)) return; /* no diffuse, and no specular leak behind the surface */
    if (ndl > 1) ndl = 1;
    for (int c = 0; c < 3; c++) acc[1][c] += contribl((real)m->diffuse[c], (real)src->diffuse[c], ndl * spot, den);
#endif
    if (!ll->spec || !V) return; /* V NULL: the eye at the point, no specular term (1.1) */
    real omx;
    if (!x->blinn) {
        real d[3];
        for (int c = 0; c < 3; c++) d[c] = 2 * ndl * N[c] - L[c] - V[c];
        omx = dotl(d, d) / 2; /* 1 - R.V */
    } else {
        real h[3] = {L[0] + V[0], L[1] + V[1], L[2] + V[2]}, H[3];
        if (normalizel(h, H) == 0) {
            omx = 1; /* s = 0 where L + V = 0 */
        } else {
            real d[3] = {N[0] - H[0], N[1] - H[1], N[2] - H[2]};
            omx = dotl(d, d) / 2; /* 1 - N.H */
        }
    }
#if WIDE_LDBL
    real f = pow1ml(omx, x->shin) * g;
    for (int c = 0; c < 3; c++) acc[2][c] += ll->kls[c] * f;
#else
    real f = pow1ml(omx, x->shin) * spot;
    for (int c = 0; c < 3; c++) acc[2][c] += contribl((real)m->specular[c], (real)src->specular[c], f, den);
#endif
}

struct pjob {
    const struct phong_scene *s;
    const struct lctx *x;
    const struct llight *lt;
    const real *ambsum;
    const double (*points)[3];
    double (*rgb)[3];
    const struct phong_terms *terms;
    size_t k0, k1;
    const atomic_int *cancel; /* NULL, or checked every PHONG__POINTS_CHECK points */
};

/* points between two looks at the cancellation flag */
#define PHONG__POINTS_CHECK 256

/* points [k0, k1): each point depends on nothing but the scene, so any split
 * over threads gives the same bits */
static void shade_range(const struct pjob *J)
{
    const struct phong_scene *s = J->s;
    const struct lctx *x = J->x;
    size_t k0 = J->k0, k1 = J->k1;
    for (size_t k = k0; k < k1; k++) {
        if (J->cancel && (k - k0) % PHONG__POINTS_CHECK == 0 &&
            atomic_load_explicit(J->cancel, memory_order_relaxed))
            return;
        real d[3], N0[3], P[3], N[3], V[3];
        for (int c = 0; c < 3; c++) d[c] = (real)J->points[k][c] - (real)s->center[c];
        normalizel(d, N0);
        for (int c = 0; c < 3; c++) P[c] = x->r * N0[c]; /* P - C = r norm(p - C) */
        bool inside;
        if (x->persp) {
            inside = x->eye_inside;
        } else {
            /* O = P - ((P - E).w) w, the foot of P on the eye's plane */
            real pe[3] = {P[0] - x->Ep[0], P[1] - x->Ep[1], P[2] - x->Ep[2]};
            real t = dotl(pe, x->w), O[3], on[3];
            for (int c = 0; c < 3; c++) O[c] = P[c] - t * x->w[c];
            inside = normalizel(O, on) < x->r;
        }
        for (int c = 0; c < 3; c++) N[c] = inside ? -N0[c] : N0[c];
        /* the viewer, or NULL where there is none (Vp) */
        const real *Vp = V;
        if (x->localv) {
            real ev[3] = {x->Ep[0] - P[0], x->Ep[1] - P[1], x->Ep[2] - P[2]};
            /* an eye exactly on the point (E = P) has no direction to it: V
             * is undefined, and the contract (1.1) gives every light no
             * specular term there, whatever the model and shininess, as a
             * light at d = 0 gives nothing; ambient and diffuse stay */
            if (normalizel(ev, V) == 0) Vp = NULL;
        } else {
            memcpy(V, x->Vinf, sizeof V);
        }
        real acc[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
        for (size_t i = 0; i < s->nlights; i++) {
            if (s->lights[i].type == PHONG_LIGHT_AMBIENT) continue;
            if (i < PHONG__MAXL) {
                if (!J->lt[i].active) continue; /* all of k L zero: adds exactly 0 */
                light_at(x, &J->lt[i], P, N, Vp, acc);
            } else {
                /* beyond the table: prepared on the fly (same numbers) */
                struct llight one;
                llight_init(s, &s->lights[i], &one);
                light_at(x, &one, P, N, Vp, acc);
            }
        }
        for (int c = 0; c < 3; c++) {
            real amb = J->ambsum[c] + acc[0][c];
            real I = (real)s->material.emission[c] + amb + acc[1][c] + acc[2][c];
            J->rgb[k][c] = (double)(I > 1 ? 1 : I > 0 ? I : 0);
            if (J->terms) {
                /* a sum beyond the double range is reported as DBL_MAX, not
                 * inf: JSON has no infinity, and DBL_MAX is the double
                 * nearest the exact value towards zero */
                if (J->terms->emission) J->terms->emission[k][c] = s->material.emission[c];
                if (J->terms->ambient) J->terms->ambient[k][c] = (double)(amb < (real)DBL_MAX ? amb : (real)DBL_MAX);
                if (J->terms->diffuse) J->terms->diffuse[k][c] = (double)(acc[1][c] < (real)DBL_MAX ? acc[1][c] : (real)DBL_MAX);
                if (J->terms->specular) J->terms->specular[k][c] = (double)(acc[2][c] < (real)DBL_MAX ? acc[2][c] : (real)DBL_MAX);
            }
        }
    }
}

/* The points [0, n) on the calling thread: a caller splits a large set
 * over threads (src/output/pipeline.c), as each point depends on nothing
 * but the scene. */
enum phong_result phong_shade_points(const struct phong_scene *s, const double (*points)[3], size_t n,
                                     double (*rgb)[3], const struct phong_terms *terms,
                                     const atomic_int *cancel)
{
    struct lctx x;
    memset(&x, 0, sizeof x);
    x.s = s;
    x.r = (real)s->radius;
    const struct phong_camera *cam = &s->camera;
    real g[3];
    for (int c = 0; c < 3; c++) {
        x.Ep[c] = (real)cam->eye[c] - (real)s->center[c];
        g[c] = (real)cam->look_at[c] - (real)cam->eye[c];
    }
    normalizel(g, x.w);
    for (int c = 0; c < 3; c++) x.Vinf[c] = -x.w[c];
    x.persp = cam->projection == PHONG_PERSPECTIVE;
    x.localv = x.persp && s->local_viewer;
    real en[3];
    x.eye_inside = x.persp && normalizel(x.Ep, en) < x.r;
    x.blinn = s->specular_model == PHONG_MODEL_BLINN_PHONG;
    x.shin = (real)s->material.shininess;
    struct llight lt[PHONG__MAXL];
    for (size_t i = 0; i < s->nlights && i < PHONG__MAXL; i++)
        if (s->lights[i].type != PHONG_LIGHT_AMBIENT) llight_init(s, &s->lights[i], &lt[i]);
    real ambsum[3] = {0, 0, 0};
    for (size_t i = 0; i < s->nlights; i++) {
        const struct phong_light *L = &s->lights[i];
        if (L->type != PHONG_LIGHT_AMBIENT) continue;
        for (int c = 0; c < 3; c++) ambsum[c] += (real)s->material.ambient[c] * (real)L->color[c];
    }
    struct pjob job = {s, &x, lt, ambsum, points, rgb, terms, 0, n, cancel};
    shade_range(&job);
    return cancel && atomic_load(cancel) ? PHONG_CANCELLED : PHONG_OK;
}
