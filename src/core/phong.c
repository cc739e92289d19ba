/* phong.c -- the contract's Phong model in double precision: points, the
 * scalar DOUBLE image path, the output transfer, and the path choice.
 *
 * The scalar code here (phong__trace_double, shade_light, pow_from_1m) is
 * the DOUBLE path's definition. Its rows are rendered by the batched kernel
 * of phong_dbatch.c, the same operations in the same order on vectorised
 * batches, whenever phong__dbatch_ok (the same bytes, so the choice is only
 * about speed), and by render_row_scalar below otherwise (more than 64
 * lights, absurd radii, runs of a few pixels). A change to the arithmetic
 * here must be mirrored there: test_phong compares the two bit for bit.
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
#include "core/phong_impl.h"

#include <float.h>
#include <math.h>
#include <pthread.h>
#include <string.h>

/* Test hook: non-zero disables the per-row span culling (every pixel is
 * traced), so that a test can check that culling changes no pixel. */
int phong__debug_nocull;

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
 * (x a h, y h) (orthographic). Returns 1 and the clamped colour on a hit. */
int phong__trace_double(const struct phong__ctx *x, double X, double Y, double out[3])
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
        out[c] = fmin(1, fmax(0, I));
    }
    return 1;
}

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

const char *phong_path_name(enum phong_path p)
{
    switch (p) {
    case PHONG_PATH_DOUBLE: return "double";
    case PHONG_PATH_FLOAT: return "float";
    case PHONG_PATH_AUTO: break;
    }
    return "auto";
}

size_t phong_image_bytes(const struct phong_scene *s)
{
    size_t ch = s->image.alpha ? 4 : 3;
    return (size_t)s->image.region[2] * s->image.region[3] * ch * (s->image.bit_depth / 8);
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
    if (phong__debug_nocull) return;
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

/* ---- the image ---- */

void phong__out_init(const struct phong_scene *s, struct phong__out *o)
{
    const struct phong_image *im = &s->image;
    o->bits = im->bit_depth;
    o->srgb = im->encoding == PHONG_ENCODING_SRGB;
    o->alpha = im->alpha;
    o->ch = im->alpha ? 4 : 3;
    o->kk = im->samples * im->samples;
    o->t8 = o->bits == 8 ? phong__enc8_table(o->srgb) : NULL;
    o->lin8 = phong__enc8_table(false);
    for (int c = 0; c < 3; c++) {
        double b = fmin(1, fmax(0, im->background[c]));
        o->bgc[c] = b;
        o->bgq[c] = phong__encode(o, b);
    }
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
/* each table is built on its first use (the sRGB one costs ~16k pow calls,
 * ~0.5 ms, once per process) */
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
    for (uint32_t q = 1; q <= 255; q++) {
        /* smallest v in (0, 1] with code >= q: the code of 0 is 0, of 1 is 255 */
        uint64_t lo = 0, hi = double_to_bits(1.0); /* code(lo) < q <= code(hi) */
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

/* Writes the pixel whose hit samples sum to sum[] (clamped colours) with
 * nhit of kk samples hitting. */
void phong__finish_pixel(const struct phong__out *o, void *row, uint32_t col, const double sum[3],
                         unsigned nhit)
{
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

/* The background pixels [c0, c1) of a row: one pixel written, then copied
 * in doubling blocks (memcpy speed). */
static void fill_bg(const struct phong__out *o, void *row, uint32_t c0, uint32_t c1)
{
    if (c0 >= c1) return;
    uint32_t q[4] = {o->bgq[0], o->bgq[1], o->bgq[2], 0};
    phong__put(o, row, c0, q);
    size_t px = (size_t)o->ch * (o->bits / 8);
    char *p = (char *)row + (size_t)c0 * px;
    size_t have = px, total = (size_t)(c1 - c0) * px;
    while (have < total) {
        size_t n = have < total - have ? have : total - have;
        memcpy(p + have, p, n);
        have += n;
    }
}

/* Test hook: non-zero keeps the DOUBLE path on its scalar loop (no batched
 * kernel), so that a test can compare the two bit for bit. */
int phong__debug_nodbatch;

/* The scalar DOUBLE loop: one phong__trace_double per sample. */
static uint64_t render_row_scalar(const struct phong__ctx *x, const struct phong__out *o, uint32_t j,
                                  uint32_t c0, uint32_t c1, void *row)
{
    const struct phong_image *im = &x->s->image;
    uint32_t rx = im->region[0], k = im->samples;
    uint64_t shaded = 0;
    for (uint32_t i = c0; i < c1; i++) {
        double sum[3] = {0, 0, 0};
        unsigned nhit = 0;
        for (uint32_t q = 0; q < k; q++) {
            double Y = phong__Y(x, j, q);
            for (uint32_t p = 0; p < k; p++) {
                double c[3];
                if (phong__trace_double(x, phong__X(x, i, p), Y, c)) {
                    nhit++;
                    sum[0] += c[0];
                    sum[1] += c[1];
                    sum[2] += c[2];
                }
            }
        }
        phong__finish_pixel(o, row, i - rx, sum, nhit);
        shaded++;
    }
    return shaded;
}

/* The float path's fallback: its scattered pixels through the gathered
 * batch (a lane each; the same bytes as the scalar loop, which renders them
 * where the batch does not). Replaces a per-run call of the row kernel with
 * the scalar loop for runs under 4 pixels: 2-eight-lights at 1024^2 (3.4 %
 * of its pixels fall back, nearly all isolated) went from 11.4 to 9.5 ms. */
uint64_t phong__render_cols_double(const struct phong__ctx *x, const struct phong__out *o, uint32_t j,
                                   const uint32_t *cols, uint32_t n, void *row)
{
    if (!phong__debug_nodbatch && phong__dbatch_ok(x)) return phong__render_cols_dbatch(x, o, j, cols, n, row);
    for (uint32_t m = 0; m < n; m++) render_row_scalar(x, o, j, cols[m], cols[m] + 1, row);
    return n;
}

struct job {
    const struct phong__ctx *x;
    const struct phong__out *o;
    bool use_float;
    bool use_dbatch; /* DOUBLE rows by the batched kernel (phong_dbatch.c) */
    const void *fctx;
    void *out;
    unsigned tid, nthreads;
    uint64_t shaded;
    const atomic_int *cancel; /* NULL, or looked at before every row and chunk */
};

/* With a cancellation flag a row's span is rendered in chunks of about this
 * many samples x (1 + lights), so that the flag is seen often enough; the
 * columns of a chunk are a multiple of 8 (whole batches of the float path
 * from 2 x 2 samples up, 8 lanes of the double path). A variable so that a
 * test can make every chunk 8 columns. */
unsigned phong__cancel_chunk_work = 262144u;

static bool cancelled(const struct job *jb)
{
    return jb->cancel && atomic_load_explicit(jb->cancel, memory_order_relaxed);
}

static void *worker(void *arg)
{
    struct job *jb = arg;
    const struct phong__ctx *x = jb->x;
    const struct phong_image *im = &x->s->image;
    uint32_t rx = im->region[0], ry = im->region[1], rw = im->region[2], rh = im->region[3];
    size_t rowbytes = (size_t)rw * jb->o->ch * (jb->o->bits / 8);
    /* Rows interleaved over the threads: the sphere's rows are spread evenly. */
    /* columns per chunk: the whole span without a flag */
    uint32_t chunk = UINT32_MAX;
    if (jb->cancel) {
        uint64_t per = (uint64_t)im->samples * im->samples * (1u + (unsigned)x->n_active);
        uint64_t c = phong__cancel_chunk_work / per;
        chunk = c < 8 ? 8 : (uint32_t)(c / 8 * 8);
    }
    for (uint32_t jj = jb->tid; jj < rh; jj += jb->nthreads) {
        if (cancelled(jb)) return NULL;
        uint32_t j = ry + jj;
        void *row = (char *)jb->out + rowbytes * jj;
        uint32_t i0, i1;
        phong__row_span(x, j, &i0, &i1);
        if (i0 < rx) i0 = rx;
        if (i1 > rx + rw) i1 = rx + rw;
        if (i0 >= i1) {
            fill_bg(jb->o, row, 0, rw);
            continue;
        }
        fill_bg(jb->o, row, 0, i0 - rx);
        fill_bg(jb->o, row, i1 - rx, rw);
        for (uint32_t c0 = i0; c0 < i1; c0 = i1 - c0 > chunk ? c0 + chunk : i1) {
            uint32_t c1 = i1 - c0 > chunk ? c0 + chunk : i1;
            if (c0 > i0 && cancelled(jb)) return NULL;
            if (jb->use_float) jb->shaded += phong__render_row_float(jb->fctx, x, jb->o, j, c0, c1, row);
            else if (jb->use_dbatch) jb->shaded += phong__render_row_dbatch(x, jb->o, j, c0, c1, row);
            else jb->shaded += render_row_scalar(x, jb->o, j, c0, c1, row);
        }
    }
    return NULL;
}

int phong_render(const struct phong_scene *s, enum phong_path path, unsigned nthreads, void *out,
                 struct phong_render_info *info)
{
    return phong_render_cancellable(s, path, nthreads, out, info, NULL);
}

int phong_render_cancellable(const struct phong_scene *s, enum phong_path path, unsigned nthreads,
                             void *out, struct phong_render_info *info, const atomic_int *cancel)
{
    struct phong__ctx x;
    phong__ctx_init(s, &x);
    phong__span_init(&x);
    struct phong__out o;
    phong__out_init(s, &o);
    if (path == PHONG_PATH_AUTO) path = phong_choose_path(s);
    struct phong__fctx fx;
    bool use_float = path == PHONG_PATH_FLOAT && phong__fctx_init(&x, &fx);
    if (!use_float) path = PHONG_PATH_DOUBLE;
    /* the DOUBLE path in batches wherever that is faster (the same bytes) */
    bool use_dbatch = !use_float && !phong__debug_nodbatch && phong__dbatch_ok(&x);
    const struct phong_image *im = &s->image;
    uint64_t work = (uint64_t)im->region[2] * im->region[3] * im->samples * im->samples;
    unsigned T = nthreads < 1 ? 1 : nthreads;
    if (T > PHONG__MAXT) T = PHONG__MAXT;
    /* small jobs: a thread costs more than it saves (create + join measured
     * 28 us at best, ~120 us on a loaded 2-core machine). Work counts the
     * samples times the lights that are not ambient: the default scene at
     * 512^2 (one light) rendered in 0.56 ms on one thread and 0.69 ms on two
     * on the 2-core VM in `make bench` before this cut-off (auto and auto x2
     * rows), at 1024^2 in 2.10 and 1.54 ms (still so in bench/RESULTS.md). */
    uint64_t lights = x.nfast > 1 ? (uint64_t)x.nfast : 1;
    if (work * lights < PHONG__THREAD_MIN_WORK) T = 1;
    if (T > im->region[3]) T = im->region[3];
    struct job jobs[PHONG__MAXT];
    pthread_t th[PHONG__MAXT];
    for (unsigned t = 0; t < T; t++) {
        jobs[t] = (struct job){&x, &o, use_float, use_dbatch, &fx, out, t, T, 0, cancel};
    }
    unsigned started = 0;
    int rc = 0;
    for (unsigned t = 1; t < T; t++) {
        if (pthread_create(&th[t], NULL, worker, &jobs[t]) != 0) {
            rc = -1;
            break;
        }
        started = t;
    }
    worker(&jobs[0]);
    for (unsigned t = 1; t <= started; t++) pthread_join(th[t], NULL);
    if (info) {
        info->path = path;
        info->pixels_shaded = 0;
        for (unsigned t = 0; t < T; t++) info->pixels_shaded += jobs[t].shaded;
    }
    if (rc == 0 && cancel && atomic_load(cancel)) rc = PHONG_CANCELLED;
    return rc;
}
