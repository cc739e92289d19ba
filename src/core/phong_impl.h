/* phong_impl.h -- private to src/phong*.c: the per-scene precomputation shared
 * by the double and float paths. Not part of the API. */
#ifndef PHONGD_PHONG_IMPL_H
#define PHONGD_PHONG_IMPL_H

#include "phong.h"

#define PHONG__MAXL 64 /* lights precomputed per scene; more are prepared on the fly */
#define PHONG__MAXT 64 /* threads */
#define PHONG__THREAD_MIN_WORK 1048576 /* samples x lights below this stay on one thread (phong_render) */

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

/* 8-bit output codes by threshold (phong.c): thr[q] is the smallest double
 * whose code is q (thr[0] = -inf, thr[256] = +inf), start[b] the code of
 * b / BUCKETS. */
#define PHONG__ENC8_BUCKETS 4096
struct phong__enc8 {
    double thr[257];
    uint8_t start[PHONG__ENC8_BUCKETS + 1];
    unsigned maxstep; /* most thresholds inside one bucket (1: one step suffices) */
    float fthr[257];  /* the smallest float whose code is q: the same codes for float inputs */
};
const struct phong__enc8 *phong__enc8_table(bool srgb);

/* The 8-bit code of v (clamped to [0, 1]): exactly phong_quantize(v, 8), or
 * with the sRGB table phong_quantize(phong_srgb_encode(v), 8). */
static inline uint32_t phong__encode8(const struct phong__enc8 *e, double v)
{
    if (!(v > 0)) v = 0;
    if (v > 1) v = 1;
    /* at most one threshold per bucket (thresholds are >= 1 / (255 * 12.92)
     * apart, sRGB's steepest slope; a bucket is 1 / 4096): one step */
    uint32_t q = e->start[(uint32_t)(v * PHONG__ENC8_BUCKETS)];
    return q + (v >= e->thr[q + 1]);
}

struct phong__out {
    unsigned bits, ch, kk;
    bool srgb, alpha;
    double bgc[3];
    uint32_t bgq[3];
    const struct phong__enc8 *t8, *lin8; /* 8 bit: this image's table, and the linear one (alpha) */
};

/* the float path's scene constants, in units of r relative to C */
struct phong__flight {
    int type; /* 1 directional, 2 point, 3 spot */
    float L[3], pos[3], S[3];
    float kc, kl, kq, cosc, expo; /* cosc: 1 - cos(cutoff) (the cone test is on 1 - c) */
    int cone, has_s;
    float wa[3], wd[3], ws[3];
};

struct phong__fctx {
    float w[3], u[3], v[3], LA[3], Vinf[3];
    float gl, shin;
    uint32_t ishin; /* shininess if it is an integer in [1, 2^20], else 0 */
    int persp, localv, inside, blinn, nl;
    float base[3];
    struct phong__flight l[PHONG__MAXL];
};

void phong__light_prep(const struct phong_scene *s, const struct phong_light *L,
                       struct phong__light *o);
void phong__ctx_init(const struct phong_scene *s, struct phong__ctx *x);
void phong__span_init(struct phong__ctx *x);
void phong__row_span(const struct phong__ctx *x, uint32_t j, uint32_t *i0, uint32_t *i1);
void phong__shade_all(const struct phong__ctx *x, const double P[3], const double N[3],
                      const double V[3], double acc[3][3]);
int phong__trace_double(const struct phong__ctx *x, double X, double Y, double out[3]);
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
void phong__out_init(const struct phong_scene *s, struct phong__out *o);
uint32_t phong__encode(const struct phong__out *o, double v);
void phong__put(const struct phong__out *o, void *row, uint32_t col, const uint32_t q[4]);
void phong__finish_pixel(const struct phong__out *o, void *row, uint32_t col, const double sum[3],
                         unsigned nhit);

/* float path (phong_float.c): returns false if the scene does not fit it */
float phong__test_pow_float(float omx, double n);
bool phong__fctx_init(const struct phong__ctx *x, struct phong__fctx *f);
uint64_t phong__render_row_float(const void *fctx, const struct phong__ctx *x,
                                 const struct phong__out *o, uint32_t j, uint32_t c0, uint32_t c1,
                                 void *row);

/* samples x (1 + lights) per chunk of a row under a cancellation flag
 * (phong.c; a test sets it to 1 for 8-column chunks) */
extern unsigned phong__cancel_chunk_work;

/* ---- the DOUBLE path's batched kernel (phong_dbatch.c) ---- */
/* true if phong__render_row_dbatch should render this scene's rows (it is
 * the scalar DOUBLE arithmetic, bit for bit; this gate is about speed) */
bool phong__dbatch_ok(const struct phong__ctx *x);
/* The DOUBLE path's pixels c0..c1-1 of row j (image columns; the row buffer
 * holds the region's), computed in batches: the scalar loop's bytes;
 * returns the pixels shaded */
uint64_t phong__render_row_dbatch(const struct phong__ctx *x, const struct phong__out *o, uint32_t j,
                                  uint32_t c0, uint32_t c1, void *row);
/* the same bytes for the n pixels of row j at image columns cols[] (any
 * order, each once): the float path's scattered fallback pixels */
uint64_t phong__render_cols_dbatch(const struct phong__ctx *x, const struct phong__out *o, uint32_t j,
                                   const uint32_t *cols, uint32_t n, void *row);
/* phong__render_cols_dbatch where the batch may render (phong__dbatch_ok),
 * else the scalar loop pixel by pixel (phong.c) */
uint64_t phong__render_cols_double(const struct phong__ctx *x, const struct phong__out *o, uint32_t j,
                                   const uint32_t *cols, uint32_t n, void *row);
/* test hook: the batch's 16-bit linear codes of v[0..n) (phong_quantize's) */
void phong__test_quant16(const double *v, uint32_t *q, int n);
/* test hook: the batch's hits and clamped colours of n <= 64 samples (X[m], Y) */
void phong__test_dbatch_trace(const struct phong__ctx *x, const double *X, int n, double Y, int *hit,
                              double (*rgb)[3]);
/* test hook: the same for np pixels of row j, sample row q, from column ia
 * (np * samples <= 64), with the renderer's offsets */
void phong__test_dbatch_row(const struct phong__ctx *x, uint32_t j, uint32_t q, uint32_t ia, uint32_t np,
                            int *hit, double (*rgb)[3]);

#endif
