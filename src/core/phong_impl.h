/* phong_impl.h -- private to src/core/: what the dispatcher, the kernels and
 * the shared shading code say to each other. Not part of the API.
 *
 * Who calls whom (no cycle: every arrow points down this list):
 *
 *   phong.c         the dispatcher: phong_render, the threads, the path
 *                   choice, the per-row span and background; calls a kernel
 *                   for each row's span, and hands the float kernel's
 *                   uncertified pixels to a DOUBLE kernel
 *   phong_float.c   the FLOAT kernel                   \
 *   phong_dbatch.c  the DOUBLE path's batched kernel    > call only the two
 *   phong_scalar.c  the DOUBLE path's scalar loop      /  files below
 *   phong_shade.c   the DOUBLE arithmetic's definition: per-scene setup, one
 *                   ray (phong__trace_double), one light, the row spans
 *   phong_colour.c  the output transfer: sRGB, quantisation, the 8-bit
 *                   tables, writing a pixel
 *
 * phong_linear.c (phong_render_linear: unclamped pixels for EXR) is a
 * dispatcher beside phong.c: its threads and rows, and its own copy of
 * phong__trace_double's ray that keeps I unclamped; it calls phong_shade.c
 * only.
 *
 * phong_points.c (phong_shade_points: its threads) and phong_exact.c (one
 * point's correctly rounded numbers, phong_exact.h) stand apart and use none
 * of this. Test-only entry points are in phong_test.h. */
#ifndef PHONGD_PHONG_IMPL_H
#define PHONGD_PHONG_IMPL_H

#include "phong.h"

#define PHONG__MAXL 64 /* lights precomputed per scene; more are prepared on the fly */
#define PHONG__MAXT 64 /* threads */
#define PHONG__THREAD_MIN_WORK 1048576 /* samples x lights below this stay on one thread (phong_render) */
#define PHONG__POOL_MIN_WORK 65536     /* the same with a lent pool (phong_render_exec): 256^2, one light */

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

/* 8-bit output codes by threshold (phong_colour.c): thr[q] is the smallest double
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
    enum phong_light_type type; /* never ambient: ambient lights are in base */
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

/* ---- phong_shade.c: the DOUBLE arithmetic (every kernel reproduces it or
 * falls back to it) ---- */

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
/* The DOUBLE path's one sample: 1 and its clamped colour on a hit, else 0. */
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

/* ---- phong_colour.c: the output transfer ---- */

void phong__out_init(const struct phong_scene *s, struct phong__out *o);
/* The code of the clamped colour channel v in this image's encoding. */
uint32_t phong__encode(const struct phong__out *o, double v);
/* Writes the codes q[0..ch) of pixel col of row. */
void phong__put(const struct phong__out *o, void *row, uint32_t col, const uint32_t q[4]);
/* Writes the pixel whose hit samples sum to sum[] (clamped colours), nhit of
 * the kk samples hitting: the one definition of a pixel's value. */
void phong__finish_pixel(const struct phong__out *o, void *row, uint32_t col, const double sum[3],
                         unsigned nhit);

/* ---- the kernels: each renders pixels of one row into the region's row
 * buffer (image columns c0 .. c1 - 1 at row offsets c - region x) ---- */

/* phong_scalar.c: the DOUBLE path by phong__trace_double per sample (the
 * definition; the batched kernel gives its bytes). Returns c1 - c0. */
uint64_t phong__render_row_scalar(const struct phong__ctx *x, const struct phong__out *o, uint32_t j,
                                  uint32_t c0, uint32_t c1, void *row);

/* phong_dbatch.c: true if phong__render_row_dbatch should render this
 * scene's rows (it is the scalar DOUBLE arithmetic, bit for bit; this gate is
 * about speed) */
bool phong__dbatch_ok(const struct phong__ctx *x);
/* The DOUBLE path's pixels c0..c1-1 of row j, computed in batches: the
 * scalar loop's bytes; returns the pixels shaded */
uint64_t phong__render_row_dbatch(const struct phong__ctx *x, const struct phong__out *o, uint32_t j,
                                  uint32_t c0, uint32_t c1, void *row);
/* the same bytes for the n pixels of row j at image columns cols[] (any
 * order, each once): the float path's scattered fallback pixels */
uint64_t phong__render_cols_dbatch(const struct phong__ctx *x, const struct phong__out *o, uint32_t j,
                                   const uint32_t *cols, uint32_t n, void *row);

/* phong_float.c: the float constants of a scene; false (f unspecified) if
 * the scene is outside the range where the float path holds the bound */
bool phong__fctx_init(const struct phong__ctx *x, struct phong__fctx *f);
/* The pixels of a float row the kernel cannot certify: their bytes are to be
 * written by the DOUBLE path after the kernel returns. */
#define PHONG__FALLBACK_MAX 512 /* at least one float batch's pixels */
struct phong__fallback {
    uint32_t n;
    uint32_t col[PHONG__FALLBACK_MAX]; /* image columns, ascending */
};
/* Renders pixels c0, c0 + 1, ... of row j by the float batches and appends
 * to fb the ones it cannot certify. Stops at c1, or before a batch whose
 * pixels might not fit into fb; returns the column where it stopped (more
 * than c0 if fb had room for a batch: an empty fb always has). Every pixel
 * from c0 to that column is written (the listed ones provisionally). */
uint32_t phong__render_row_float(const struct phong__fctx *F, const struct phong__ctx *x,
                                 const struct phong__out *o, uint32_t j, uint32_t c0, uint32_t c1,
                                 void *row, struct phong__fallback *fb);

/* ---- phong.c: the dispatcher ---- */

/* Switches that change how an image is rendered but never its bytes. They
 * exist so that the tests can prove that (against the same render without
 * them); phong_render passes none. */
struct phong__render_opts {
    bool no_cull;       /* trace every pixel: no per-row span culling */
    bool scalar_double; /* the DOUBLE path on its scalar loop, never the batched kernel */
    /* phong_render_cancellable's flag (NULL: none); with one, a row's span
     * is rendered in chunks of about chunk_work samples x (1 + lights)
     * (0: PHONG__CANCEL_CHUNK_WORK; a test sets 1 for 8-column chunks) */
    const atomic_int *cancel;
    unsigned chunk_work;
};
#define PHONG__CANCEL_CHUNK_WORK 262144u
/* phong_render with opts (NULL: none set). */
int phong__render_with(const struct phong_scene *s, enum phong_path path, unsigned nthreads, void *out,
                       struct phong_render_info *info, const struct phong__render_opts *opts);

/* ---- linear output (phong_linear.c) ---- */
/* phong__trace_double's ray and hit, returning I unclamped: 1 and I on a hit */
int phong__trace_linear(const struct phong__ctx *x, double X, double Y, double out[3]);

#endif
