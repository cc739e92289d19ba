/* phong_shade.c -- the contract's Phong model in double precision: the
 * per-scene constants, one pixel ray (phong__trace_double), one light
 * (shade_light), and the per-row span of the sphere on the screen.
 *
 * This is the DOUBLE path's definition, shared by the kernels: the scalar
 * loop (phong_scalar.c) calls it per sample, the batched kernel
 * (phong_dbatch.c) performs the same operations in the same order on
 * vectorised batches and calls phong__trace_double for a lane that takes a
 * rare branch, and the float kernel falls back to those two. A change to the
 * arithmetic here must be mirrored in phong_dbatch.c: test_phong compares
 * the two bit for bit. It calls nothing else in the core.
 *
 * Numerics (the error budget is in the header and api/CHOICES.md):
 * - Everything is relative to the sphere's centre C: lights and eyes near a
 *   far-away sphere keep their digits.
 * - A pixel ray is anchored at the point where it crosses the look_at plane,
 *   Q = look_at + |look_at - E| (x a t u + y t v) (perspective) or
 *   Q = look_at + x a h u + y h v (orthographic). Its offset from C is then
 *   computed from the small screen offsets, not as the difference of two
 *   large numbers, so a tiny sphere far away (radius 1 at 1e8) is hit where
 *   the exact ray hits it, and the rounding of D only acts over |Q - P|.
 * - Ray/sphere: Haines, Guenther and Akenine-Moeller, "Precision Improvements
 *   for Ray/Sphere Intersection" (Ray Tracing Gems, 2019): with f = Q - C,
 *   b = f.D, p = f - b D (the closest approach), disc = r^2 - |p|^2 and the
 *   hit point P - C = p -/+ sqrt(disc) D, with no cancellation.
 * - s^n is exp(n log1p(-(1 - s))) with 1 - s computed directly as
 *   |R - V|^2 / 2 or |N - H|^2 / 2 (unit vectors), and 1 - c = |L + S|^2 / 2
 *   for the spot cone: s^n has condition number n near s = 1, 1 - s does not.
 * - Products that may overflow are ordered so that inf never meets 0 (no NaN).
 */
#include "phong.h"
#include "core/phong_shade.h"

#include <float.h>
#include <math.h>
#include <string.h>

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* x / |x| and |x|, scaled by the largest component first so that neither
 * 1e-200 nor 1e200 under- or overflows in the squares. Returns 0 for 0. */
static double normalize3(const double x[3], double out[3])
{
    double m = fmax(fabs(x[0]), fmax(fabs(x[1]), fabs(x[2])));
    if (m == 0) {
        out[0] = out[1] = out[2] = 0;
        return 0;
    }
    double y[3] = {x[0] / m, x[1] / m, x[2] / m};
    double l = sqrt(dot3(y, y));
    out[0] = y[0] / l;
    out[1] = y[1] / l;
    out[2] = y[2] / l;
    return l * m;
}

static void cross3(const double a[3], const double b[3], double o[3])
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

/* x^n for x = 1 - omx in [0, 1], from omx = 1 - x directly: exp(n log1p(-omx)).
 * x^0 = 1 for every x >= 0 (0^0 included), 0^n = 0 for n > 0. */
static double pow_from_1m(double omx, double n)
{
    if (n == 0) return 1;
    if (omx >= 1) return 0;
    if (omx <= 0) return 1;
    if (n == 1) return 1 - omx;
    if (n <= 65536 && n == floor(n)) {
        /* Binary powering: the k-th power's roundings add at most (n - 1)
         * 2^-53 relative (7.3e-12 at n = 65536) and the rounding of 1 - omx
         * n 2^-53 more, against the ~1e-9 an 8-bit or 16-bit image needs.
         * Only while every partial power is normal: below 1e-290 the
         * exact-range exp/log form takes over (colours may be 1e300). */
        double x = 1 - omx, a = x;
        uint32_t k = (uint32_t)n;
        int top = 31;
        while (!(k >> top & 1u)) top--;
        for (int bit = top - 1; bit >= 0; bit--) {
            a *= a;
            if (k >> bit & 1u) a *= x;
            if (a < 1e-290) return exp(n * log1p(-omx));
        }
        return a;
    }
    return exp(n * log1p(-omx));
}

static double deg_cos(double deg)
{
    /* cos(90 deg) is exactly 0 and cos(0) exactly 1 (the contract). */
    if (deg == 90) return 0;
    if (deg == 0) return 1;
    return cos(deg * (M_PI / 180));
}

void phong__light_prep(const struct phong_scene *s, const struct phong_light *L,
                       struct phong__light *o)
{
    memset(o, 0, sizeof *o);
    o->type = L->type;
    o->src = L;
    const struct phong_material *m = &s->material;
    bool any = false;
    for (int c = 0; c < 3; c++) {
        /* k * L may overflow to inf: then the channel is inf wherever it is
         * lit, as the exact value is beyond double; wmul keeps 0 * inf away */
        o->wa[c] = m->ambient[c] * L->ambient[c];
        o->wd[c] = m->diffuse[c] * L->diffuse[c];
        o->ws[c] = m->specular[c] * L->specular[c];
        if (o->wa[c] != 0) o->has_a = any = true;
        if (o->wd[c] != 0) o->has_d = any = true;
        if (o->ws[c] != 0) o->has_s = any = true;
    }
    o->active = any && L->type != PHONG_LIGHT_AMBIENT;
    if (L->type == PHONG_LIGHT_DIRECTIONAL) {
        double nd[3] = {-L->direction[0], -L->direction[1], -L->direction[2]};
        normalize3(nd, o->L);
    }
    if (L->type == PHONG_LIGHT_POINT || L->type == PHONG_LIGHT_SPOT) {
        for (int c = 0; c < 3; c++) o->pos[c] = L->position[c] - s->center[c];
        o->kc = L->attenuation[0];
        o->kl = L->attenuation[1];
        o->kq = L->attenuation[2];
    }
    if (L->type == PHONG_LIGHT_SPOT) {
        normalize3(L->direction, o->S);
        o->cone = L->cutoff != 180;
        o->cosc = deg_cos(L->cutoff);
        o->expo = L->exponent;
    }
}

void phong__ctx_init(const struct phong_scene *s, struct phong__ctx *x)
{
    memset(x, 0, sizeof *x);
    x->s = s;
    x->r = s->radius;
    const struct phong_camera *cam = &s->camera;
    double g[3];
    for (int c = 0; c < 3; c++) {
        x->Ep[c] = cam->eye[c] - s->center[c];
        x->LAp[c] = cam->look_at[c] - s->center[c];
        g[c] = cam->look_at[c] - cam->eye[c];
    }
    x->glen = normalize3(g, x->w);
    double wu[3];
    cross3(x->w, cam->up, wu);
    normalize3(wu, x->u);
    cross3(x->u, x->w, x->v);
    x->persp = cam->projection == PHONG_PERSPECTIVE;
    x->localv = x->persp && s->local_viewer;
    for (int c = 0; c < 3; c++) x->Vinf[c] = -x->w[c];
    double a = (double)s->image.width / (double)s->image.height;
    if (x->persp) {
        double t = tan(cam->fov * (M_PI / 360));
        x->sx = a * t;
        x->sy = t;
    } else {
        double h = cam->view_height / 2;
        x->sx = a * h;
        x->sy = h;
    }
    /* A perspective ray starts at E for every pixel: inside or not is one
     * decision. (|E - C| is compared in the scaled form: no overflow.) */
    double en[3];
    double el = normalize3(x->Ep, en);
    x->eye_inside = x->persp && el < x->r;
    x->eye_dist = el;
    /* orthographic ray origins lie in the eye's plane: only a plane that cuts
     * the sphere has origins inside it */
    x->ortho_cut = !x->persp && fabs(dot3(x->Ep, x->w)) < x->r * (1 + 1e-9);
    const struct phong_material *m = &s->material;
    for (int c = 0; c < 3; c++) x->base[c] = m->emission[c];
    x->nfast = 0;
    x->n_active = 0;
    for (size_t i = 0; i < s->nlights; i++) {
        const struct phong_light *L = &s->lights[i];
        if (L->type == PHONG_LIGHT_AMBIENT) {
            for (int c = 0; c < 3; c++) {
                if (m->ambient[c] != 0 && L->color[c] != 0) x->ambsum[c] += m->ambient[c] * L->color[c];
            }
            continue;
        }
        struct phong__light tmp;
        phong__light_prep(s, L, &tmp);
        if (!tmp.active) continue;
        x->n_active++;
        if (x->nfast < PHONG__MAXL) x->lc[x->nfast++] = tmp;
        else x->overflow = true;
    }
    for (int c = 0; c < 3; c++) x->base[c] += x->ambsum[c];
    x->shin = m->shininess;
    x->blinn = s->specular_model == PHONG_MODEL_BLINN_PHONG;
}

/* |x| and x / |x| for the per-pixel vectors: the plain form when the square
 * is safely inside the double range (the common case), else the scaled one. */
static double normalize_fast(const double x[3], double out[3])
{
    double d2 = dot3(x, x);
    if (d2 > 1e-290 && d2 < 1e290) {
        double d = sqrt(d2);
        out[0] = x[0] / d;
        out[1] = x[1] / d;
        out[2] = x[2] / d;
        return d;
    }
    return normalize3(x, out);
}

static double len_fast(const double x[3])
{
    double d2 = dot3(x, x);
    if (d2 > 1e-290 && d2 < 1e290) return sqrt(d2);
    double t[3];
    return normalize3(x, t);
}

/* w * g for a weight w = k * L (finite, precomputed) and a factor g >= 0 that
 * may have overflowed: capped so that inf never meets a zero weight. */
static double wmul(double w, double g)
{
    return w == 0 ? 0 : w * g;
}

/* Adds one light's contribution at P (relative to C) with normal N and viewer
 * V (unit) to acc[term][channel], term 0 ambient, 1 diffuse, 2 specular. */
static void shade_light(const struct phong__ctx *x, const struct phong__light *l, const double P[3],
                        const double N[3], const double V[3], double acc[3][3])
{
    double L[3], den = 1, spot = 1;
    if (l->type == PHONG_LIGHT_DIRECTIONAL) {
        L[0] = l->L[0];
        L[1] = l->L[1];
        L[2] = l->L[2];
    } else {
        double Lv[3] = {l->pos[0] - P[0], l->pos[1] - P[1], l->pos[2] - P[2]};
        double d = normalize_fast(Lv, L);
        if (d == 0) return; /* a light at d = 0 contributes nothing */
        den = l->kc + l->kl * d + l->kq * d * d;
        if (l->type == PHONG_LIGHT_SPOT && l->cone) {
            double c = -dot3(L, l->S);
            if (c < l->cosc) return;
            if (l->expo != 0) {
                double ls[3] = {L[0] + l->S[0], L[1] + l->S[1], L[2] + l->S[2]};
                spot = pow_from_1m(dot3(ls, ls) / 2, l->expo); /* 1 - c = |L + S|^2 / 2 */
                if (spot == 0) return;
            }
        }
    }
    /* g = att * spot; den = 0 (an underflowed positive) or a huge att is capped */
    double g = spot / den;
    if (!(g <= DBL_MAX)) g = DBL_MAX;
    if (l->has_a)
        for (int c = 0; c < 3; c++) acc[0][c] += wmul(l->wa[c], g);
    double ndl = dot3(N, L);
    if (!(ndl > 0)) return; /* no diffuse, and no specular leak behind the surface */
    if (ndl > 1) ndl = 1;
    if (l->has_d)
        for (int c = 0; c < 3; c++) acc[1][c] += wmul(l->wd[c], ndl * g);
    if (l->has_s) {
        double omx;
        if (!x->blinn) {
            /* 1 - R.V = |R - V|^2 / 2 with R = 2 ndl N - L */
            double d[3];
            for (int c = 0; c < 3; c++) d[c] = 2 * ndl * N[c] - L[c] - V[c];
            omx = dot3(d, d) / 2;
        } else {
            double h[3] = {L[0] + V[0], L[1] + V[1], L[2] + V[2]}, H[3];
            if (normalize3(h, H) == 0) {
                omx = 1; /* s = 0 where L + V = 0 */
            } else {
                double d[3] = {N[0] - H[0], N[1] - H[1], N[2] - H[2]};
                omx = dot3(d, d) / 2; /* 1 - N.H = |N - H|^2 / 2 */
            }
        }
        double f = pow_from_1m(omx, x->shin);
        if (f != 0)
            for (int c = 0; c < 3; c++) acc[2][c] += wmul(l->ws[c], f * g);
    }
}

void phong__shade_all(const struct phong__ctx *x, const double P[3], const double N[3],
                      const double V[3], double acc[3][3])
{
    for (int t = 0; t < 3; t++) acc[t][0] = acc[t][1] = acc[t][2] = 0;
    for (int i = 0; i < x->nfast; i++) shade_light(x, &x->lc[i], P, N, V, acc);
    if (x->overflow) {
        /* More lights than the precomputed table holds: prepare the rest on
         * the fly (the same function, so the same numbers). */
        int seen = 0;
        for (size_t i = 0; i < x->s->nlights; i++) {
            const struct phong_light *L = &x->s->lights[i];
            if (L->type == PHONG_LIGHT_AMBIENT) continue;
            struct phong__light tmp;
            phong__light_prep(x->s, L, &tmp);
            if (!tmp.active) continue;
            if (seen++ < PHONG__MAXL) continue;
            shade_light(x, &tmp, P, N, V, acc);
        }
    }
}

/* ---- one pixel ray in double ---- */

/* Traces the ray of screen offsets (X, Y) = (x a t, y t) (perspective) or
 * (x a h, y h) (orthographic). Returns 1 and the colour on a hit: I clamped
 * to [0, 1] for the codes, I itself for linear output (the one trace of
 * both: HDR output is this function without its last step). */
int phong__trace_double(const struct phong__ctx *x, double X, double Y, double out[3],
                        enum phong__clamp clamp)
{
    double D[3], f[3], tau0;
    bool inside;
    if (x->persp) {
        double d[3];
        for (int c = 0; c < 3; c++) d[c] = x->w[c] + X * x->u[c] + Y * x->v[c];
        double dl = sqrt(dot3(d, d));
        for (int c = 0; c < 3; c++) {
            D[c] = d[c] / dl;
            f[c] = x->LAp[c] + x->glen * (X * x->u[c] + Y * x->v[c]);
        }
        tau0 = x->glen * dl;
        inside = x->eye_inside;
    } else {
        double o[3];
        for (int c = 0; c < 3; c++) {
            D[c] = x->w[c];
            double lat = X * x->u[c] + Y * x->v[c];
            f[c] = x->LAp[c] + lat;
            o[c] = x->Ep[c] + lat;
        }
        tau0 = x->glen;
        inside = x->ortho_cut && len_fast(o) < x->r;
    }
    double b = dot3(f, D);
    double p[3];
    for (int c = 0; c < 3; c++) p[c] = f[c] - b * D[c];
    /* disc = r^2 - |p|^2 as (r - |p|)(r + |p|), scaled: no overflow */
    double pl = len_fast(p);
    if (pl > x->r) return 0;
    double sq = sqrt((x->r - pl) * (x->r + pl));
    double P[3], N[3], V[3];
    double sgn;
    if (tau0 - b - sq > 0) {
        sgn = -1; /* the near root */
    } else if (tau0 - b + sq > 0) {
        sgn = 1; /* the far root: the ray starts inside */
    } else {
        return 0; /* the sphere is behind the ray */
    }
    for (int c = 0; c < 3; c++) P[c] = p[c] + sgn * sq * D[c];
    /* |P| = r to rounding: P / r is as close to the exact normal as a
     * normalisation would be */
    double ir = inside ? -1 / x->r : 1 / x->r;
    for (int c = 0; c < 3; c++) {
        N[c] = P[c] * ir;
        V[c] = x->localv ? -D[c] : x->Vinf[c];
    }
    double acc[3][3];
    phong__shade_all(x, P, N, V, acc);
    for (int c = 0; c < 3; c++) {
        double I = x->base[c] + acc[0][c] + acc[1][c] + acc[2][c];
        out[c] = clamp == PHONG__CLAMPED ? fmin(1, fmax(0, I)) : I;
    }
    return 1;
}

/* ---- the per-row screen-space span ---- */

void phong__span_init(struct phong__ctx *x)
{
    /* The sphere's centre in camera coordinates, c = C - E, taken through the
     * look_at anchor (c = glen w - (look_at - C)) so that a sphere near the
     * view axis has small, accurate lateral coordinates however far it is.
     * For perspective the rays (X, Y, 1) that hit satisfy
     * |c x (X, Y, 1)|^2 <= r^2 |(X, Y, 1)|^2, a quadratic in X per row; it is
     * an ellipse (bounded) when the cone of hitting rays lies in front of the
     * eye. Otherwise (eye inside or near the sphere, a sphere beside or behind
     * the eye) there is no culling: every pixel is traced. */
    /* in units of r, so that the squares of squares below neither under- nor
     * overflow for radius 1e-100 or 1e100 */
    double r = x->r;
    x->cx = -dot3(x->LAp, x->u) / r;
    x->cy = -dot3(x->LAp, x->v) / r;
    x->cz = (x->glen - dot3(x->LAp, x->w)) / r;
    x->cull = false;
    double mag = fmax(fabs(x->cx), fmax(fabs(x->cy), fabs(x->cz)));
    if (!(mag < 1e60)) return;
    if (x->persp) {
        double cl = x->eye_dist / r;
        if (!(cl > 1.01)) return;
        double K = (cl - 1) * (cl + 1);
        double lat = hypot(x->cx, x->cy);
        if (!(x->cz * sqrt(K) > 1.001 * lat + 1e-9 * cl)) return;
        x->K = K;
        /* relative margin: the rounding of c (1e-16 |c|) seen from r */
        x->relm = 1e-6 + 1e-13 * cl;
        x->cull = true;
    } else {
        x->relm = 1e-6 + 1e-13 * (fabs(x->cx) + fabs(x->cy));
        x->cull = true;
    }
}

/* Pixel columns [*i0, *i1) of row j that can contain a hit sample. */
void phong__row_span(const struct phong__ctx *x, uint32_t j, uint32_t *i0, uint32_t *i1)
{
    const struct phong_image *im = &x->s->image;
    uint32_t W = im->width, k = im->samples;
    if (!x->cull) {
        *i0 = 0;
        *i1 = W;
        return;
    }
    double lo = HUGE_VAL, hi = -HUGE_VAL;
    /* everything in units of r (for perspective X, Y are slopes: unchanged) */
    double r = 1, cx = x->cx, cy = x->cy, cz = x->cz;
    double unit = x->persp ? 1 : x->r;
    for (uint32_t q = 0; q < k; q++) {
        double Y = phong__Y(x, j, q) / unit;
        double xc, hw;
        if (x->persp) {
            /* c x D = (cy - cz Y, cz X - cx, cx Y - cy X):
             * A X^2 + 2 B X + Cq <= 0 with */
            double A = cz * cz + cy * cy - r * r; /* > 0: the ellipse case */
            double B = -(cz * cx + cx * cy * Y);
            double e1 = cy - cz * Y;
            double Cq = e1 * e1 + cx * cx * (1 + Y * Y) - r * r * (1 + Y * Y);
            double bb = B * B, ac = A * Cq;
            double dq = bb - ac;
            /* the rounding of the discriminant, inflated: conservative */
            double err = 1e-14 * (bb + fabs(ac) + fabs(A) * (e1 * e1 + (cx * cx + r * r) * (1 + Y * Y)));
            if (dq < -err) continue;
            dq = fmax(dq, 0) + err;
            xc = -B / A;
            hw = sqrt(dq) / A;
        } else {
            double dy = Y - cy;
            double rr = r * (1 + x->relm);
            if (fabs(dy) > rr) continue;
            xc = cx;
            hw = sqrt((rr - fabs(dy)) * (rr + fabs(dy)));
        }
        double mg = x->relm * (fabs(xc) + hw);
        if (xc - hw - mg < lo) lo = xc - hw - mg;
        if (xc + hw + mg > hi) hi = xc + hw + mg;
    }
    if (!(lo <= hi)) {
        *i0 = *i1 = 0;
        return;
    }
    /* X = (2 (i + sx) / W - 1) sx_scale: back to pixel columns, with two
     * pixels of slack on each side for the rounding of the per-sample X. */
    double a = (lo * unit / x->sx + 1) * W / 2 - 2;
    double b = (hi * unit / x->sx + 1) * W / 2 + 2;
    if (a < 0) a = 0;
    if (b > W) b = W;
    if (!(a < b)) {
        *i0 = *i1 = 0;
        return;
    }
    *i0 = (uint32_t)floor(a);
    *i1 = (uint32_t)ceil(b);
    if (*i1 > W) *i1 = W;
}
