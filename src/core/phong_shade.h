/* phong_shade.h -- private to src/core/: the DOUBLE arithmetic's definition
 * (phong_shade.c), which every kernel reproduces or falls back to: the
 * per-scene constants, one light, one ray, the per-row span. Not part of the
 * API.
 *
 * Who sees what (each file includes only the headers of what it calls):
 *
 *   phong.c         the dispatcher: phong_render_rows, the path choice, each
 *                   row's span and background; calls a kernel for each
 *                   row's span, and hands the float kernel's uncertified
 *                   pixels to a DOUBLE kernel            (all four headers)
 *   phong_float.c   the FLOAT kernel                     phong_float.h
 *   phong_dbatch.c  the DOUBLE path's batched kernel  \  phong_kernels.h
 *   phong_scalar.c  the DOUBLE path's scalar loop     /
 *   phong_shade.c   this header's functions              phong_shade.h
 *   phong_colour.c  the output transfer                  phong_colour.h
 *
 * phong_kernels.h and phong_float.h include this header and phong_colour.h;
 * no kernel sees another kernel's context or the dispatcher's test switches
 * (phong_dispatch.h). phong_points.c (phong_shade_points) and phong_exact.c
 * (one point's correctly rounded numbers, phong_exact.h) stand apart and use
 * nothing from here. */
#ifndef PHONGD_PHONG_SHADE_H
#define PHONGD_PHONG_SHADE_H

#include "phong.h"

#define PHONG__MAXL 64 /* lights precomputed per scene; more are prepared on the fly */

struct phong__light {
    enum phong_light_type type;
    const struct phong_light *src;
    bool active, has_a, has_d, has_s, cone;
    double wa[3], wd[3], ws[3]; /* k * L per channel: material times light */
    double L[3];          /* directional: norm(-direction) */
    double pos[3];        /* point, spot: position - C */
    double kc, kl, kq;
    double S[3], cosc, expo; /* spot */
};

struct phong__ctx {
    const struct phong_scene *s;
    double r;
    double Ep[3], LAp[3];   /* eye, look_at relative to C */
    double w[3], u[3], v[3], glen;
    double sx, sy;          /* X = x * sx, Y = y * sy: a t and t, or a h and h */
    bool persp, localv, eye_inside, ortho_cut;
    double eye_dist;
    double Vinf[3];
    double ambsum[3];       /* sum over ambient lights of ka * color */
    double base[3];         /* emission + ambsum */
    double shin;
    bool blinn;
    int nfast, n_active;
    bool overflow;
    struct phong__light lc[PHONG__MAXL];
    /* span culling */
    bool cull;
    double cx, cy, cz, K, relm;
};

/* One light's per-scene constants (o is overwritten; an inactive light has
 * o->active false). */
void phong__light_prep(const struct phong_scene *s, const struct phong_light *L,
                       struct phong__light *o);
/* The per-scene constants of s (x is overwritten; s must outlive x). */
void phong__ctx_init(const struct phong_scene *s, struct phong__ctx *x);
/* The span culling's constants; sets x->cull where the sphere's per-row
 * span can be bounded (phong__row_span), else clears it. */
void phong__span_init(struct phong__ctx *x);
/* Pixel columns [*i0, *i1) of row j that can contain a hit sample (the
 * whole row when x->cull is false). */
void phong__row_span(const struct phong__ctx *x, uint32_t j, uint32_t *i0, uint32_t *i1);
void phong__shade_all(const struct phong__ctx *x, const double P[3], const double N[3],
                      const double V[3], double acc[3][3]);

/* What phong__trace_double gives on a hit: I clamped to [0, 1] (the codes'
 * sample) or I itself (linear output's). The one difference between them. */
enum phong__clamp { PHONG__CLAMPED, PHONG__UNCLAMPED };
/* The DOUBLE path's one sample: 1 and its colour on a hit, else 0. */
int phong__trace_double(const struct phong__ctx *x, double X, double Y, double out[3],
                        enum phong__clamp clamp);

/* The screen offset X (in the units of phong__trace_double) of pixel column
 * i, sample p; and Y of row j, sample q. Inline: the float path calls X per
 * sample. */
static inline double phong__X(const struct phong__ctx *x, uint32_t i, uint32_t p)
{
    const struct phong_image *im = &x->s->image;
    double sx = (p + 0.5) / im->samples;
    double xs = 2 * (i + sx) / im->width - 1;
    return xs * x->sx;
}

static inline double phong__Y(const struct phong__ctx *x, uint32_t j, uint32_t q)
{
    const struct phong_image *im = &x->s->image;
    double sy = (q + 0.5) / im->samples;
    double ys = 1 - 2 * (j + sy) / im->height;
    return ys * x->sy;
}

#endif
