/* phong_linear.c -- linear, unclamped pixels for HDR output (image.format
 * "exr", contract 1.1): phong_render_linear.
 *
 * The DOUBLE path's arithmetic, sample by sample: phong__trace_linear is
 * phong__trace_double's ray and hit (phong_shade.c), operation for
 * operation, and the same phong__shade_all, but returns I itself where
 * phong__trace_double returns min(1, max(0, I)). test_exr holds the two to
 * each other on every sample of its scenes (clamp(linear) == the DOUBLE
 * path's colour, bit for bit), so a change to the hit arithmetic in
 * phong_shade.c that is not mirrored here fails there. (The copy was made
 * while phong_shade.c was being split out of phong.c; phong__trace_double
 * could now clamp this function's result instead, one definition.)
 *
 * Why the contract's 1-ulp bound holds for half and float channels: every
 * sample's I is the DOUBLE path's sum, whose relative error is that of the
 * points path's bound (~1e-12 at worst, far below float's 6e-8); the mean
 * adds non-negative terms (no cancellation), so a pixel's value is within a
 * few 1e-16 relative of the exact mean, and rounding it once to half or
 * float (output/exr.c, from the double) gives the correctly rounded value
 * except within that distance of a rounding boundary. Values from a
 * cancellation -- a diffuse term a few 1e-16 above 0 at the terminator --
 * are the exception the test's statistics count.
 */
#include "phong.h"
#include "core/phong_impl.h"

#include <math.h>
#include <pthread.h>
#include <string.h>

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* phong_shade.c's len_fast: the plain form inside the safe range, else scaled */
static double len3(const double x[3])
{
    double d2 = dot3(x, x);
    if (d2 > 1e-290 && d2 < 1e290) return sqrt(d2);
    double m = fmax(fabs(x[0]), fmax(fabs(x[1]), fabs(x[2])));
    if (m == 0) return 0;
    double y[3] = {x[0] / m, x[1] / m, x[2] / m};
    return sqrt(dot3(y, y)) * m;
}

int phong__trace_linear(const struct phong__ctx *x, double X, double Y, double out[3])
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
        inside = x->ortho_cut && len3(o) < x->r;
    }
    double b = dot3(f, D);
    double p[3];
    for (int c = 0; c < 3; c++) p[c] = f[c] - b * D[c];
    double pl = len3(p);
    if (pl > x->r) return 0;
    double sq = sqrt((x->r - pl) * (x->r + pl));
    double sgn;
    if (tau0 - b - sq > 0) sgn = -1;
    else if (tau0 - b + sq > 0) sgn = 1;
    else return 0;
    double P[3], N[3], V[3];
    for (int c = 0; c < 3; c++) P[c] = p[c] + sgn * sq * D[c];
    double ir = inside ? -1 / x->r : 1 / x->r;
    for (int c = 0; c < 3; c++) {
        N[c] = P[c] * ir;
        V[c] = x->localv ? -D[c] : x->Vinf[c];
    }
    double acc[3][3];
    phong__shade_all(x, P, N, V, acc);
    for (int c = 0; c < 3; c++) out[c] = x->base[c] + acc[0][c] + acc[1][c] + acc[2][c];
    return 1;
}

struct ljob {
    const struct phong__ctx *x;
    uint32_t row0, nrows;
    double *out;
    unsigned tid, nthreads;
    uint64_t shaded;
};

/* the value of a pixel no sample hits */
static void bg_pixel(const struct phong_image *im, double *px)
{
    for (int c = 0; c < 3; c++) px[c] = im->alpha ? 0 : im->background[c];
    if (im->alpha) px[3] = 0;
}

static void *lworker(void *arg)
{
    struct ljob *jb = arg;
    const struct phong__ctx *x = jb->x;
    const struct phong_image *im = &x->s->image;
    uint32_t rx = im->region[0], ry = im->region[1], rw = im->region[2], k = im->samples;
    unsigned ch = im->alpha ? 4 : 3;
    double kk = (double)k * k;
    for (uint32_t jj = jb->tid; jj < jb->nrows; jj += jb->nthreads) {
        uint32_t j = ry + jb->row0 + jj;
        double *row = jb->out + (size_t)jj * rw * ch;
        uint32_t i0, i1;
        phong__row_span(x, j, &i0, &i1);
        if (i0 < rx) i0 = rx;
        if (i1 > rx + rw) i1 = rx + rw;
        for (uint32_t i = rx; i < rx + rw; i++) {
            double *px = row + (size_t)(i - rx) * ch;
            if (i < i0 || i >= i1) {
                bg_pixel(im, px);
                continue;
            }
            /* the samples in phong_render's order; sums of values >= 0 */
            double sum[3] = {0, 0, 0};
            unsigned nhit = 0;
            for (uint32_t q = 0; q < k; q++) {
                double Yq = phong__Y(x, j, q);
                for (uint32_t p = 0; p < k; p++) {
                    double c[3];
                    if (phong__trace_linear(x, phong__X(x, i, p), Yq, c)) {
                        nhit++;
                        sum[0] += c[0];
                        sum[1] += c[1];
                        sum[2] += c[2];
                    }
                }
            }
            jb->shaded++;
            if (nhit == 0) {
                bg_pixel(im, px);
                continue;
            }
            for (int c = 0; c < 3; c++) {
                /* premultiplied with alpha (a miss counts 0), else a miss
                 * counts the background; kk - nhit is exact */
                double miss = im->alpha ? 0 : (kk - nhit) * im->background[c];
                px[c] = (sum[c] + miss) / kk;
            }
            if (im->alpha) px[3] = nhit / kk;
        }
    }
    return NULL;
}

/* A task of a lent parallel for: the job of its index. */
static void ljob_task(void *arg, unsigned i) { lworker((struct ljob *)arg + i); }

int phong_render_linear_exec(const struct phong_scene *s, uint32_t row0, uint32_t nrows,
                             const struct phong_exec *ex, double *out, struct phong_render_info *info)
{
    static const struct phong_exec alone = {1, NULL, NULL, NULL};
    if (!ex) ex = &alone;
    struct phong__ctx x;
    phong__ctx_init(s, &x);
    phong__span_init(&x);
    const struct phong_image *im = &s->image;
    uint64_t work = (uint64_t)im->region[2] * nrows * im->samples * im->samples;
    uint64_t lights = x.nfast > 1 ? (uint64_t)x.nfast : 1;
    bool lent = ex->parallel_for != NULL;
    unsigned T = ex->threads < 1 ? 1 : ex->threads;
    if (T > PHONG__MAXT) T = PHONG__MAXT;
    /* phong_render's cut-offs: below them a split costs more than it saves */
    if (work * lights < (lent ? PHONG__POOL_MIN_WORK : PHONG__THREAD_MIN_WORK)) T = 1;
    if (T > nrows) T = nrows ? nrows : 1;
    /* a lent pool gets more tasks than threads, as in phong_render */
    unsigned ntasks = T;
    if (lent && T > 1) {
        ntasks = 4 * T;
        if (ntasks > PHONG__MAXT) ntasks = PHONG__MAXT;
        if (ntasks > nrows) ntasks = nrows;
    }
    struct ljob jobs[PHONG__MAXT];
    for (unsigned t = 0; t < ntasks; t++) jobs[t] = (struct ljob){&x, row0, nrows, out, t, ntasks, 0};
    int rc = 0;
    if (lent && T > 1) {
        ex->parallel_for(ex->pool, ntasks, T, ljob_task, jobs);
    } else {
        pthread_t th[PHONG__MAXT];
        unsigned started = 0;
        for (unsigned t = 1; t < T; t++) {
            if (pthread_create(&th[t], NULL, lworker, &jobs[t]) != 0) {
                rc = -1;
                break;
            }
            started = t;
        }
        lworker(&jobs[0]);
        for (unsigned t = 1; t <= started; t++) pthread_join(th[t], NULL);
    }
    if (info) {
        info->path = PHONG_PATH_DOUBLE;
        info->pixels_shaded = 0;
        for (unsigned t = 0; t < ntasks; t++) info->pixels_shaded += jobs[t].shaded;
    }
    return rc;
}

int phong_render_linear(const struct phong_scene *s, uint32_t row0, uint32_t nrows, unsigned nthreads,
                        double *out, struct phong_render_info *info)
{
    struct phong_exec ex = {nthreads, NULL, NULL, NULL};
    return phong_render_linear_exec(s, row0, nrows, &ex, out, info);
}
