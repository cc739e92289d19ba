/* phong.c -- the dispatcher: phong_render (the path, the threads, each
 * row's span) and phong_choose_path.
 *
 * A render is split here and computed by the kernels: per row, the pixels
 * outside the sphere's span (phong__row_span) are a background fill and the
 * span goes to one kernel, the FLOAT kernel (phong_float.c) where the path
 * is FLOAT, else the DOUBLE path's batched kernel (phong_dbatch.c) where
 * phong__dbatch_ok, else its scalar loop (phong_scalar.c). The pixels the
 * float kernel cannot certify come back here as a list and are rendered
 * again by the DOUBLE kernel, so the kernels never call each other or this
 * file: they call only the shared shading and colour code (phong_shade.c,
 * phong_colour.c). Every choice made here is about speed; the bytes are the
 * DOUBLE path's whatever is chosen (tested).
 */
#include "phong.h"
#include "core/phong_impl.h"

#include <pthread.h>
#include <string.h>

const char *phong_path_name(enum phong_path p)
{
    switch (p) {
    case PHONG_PATH_DOUBLE: return "double";
    case PHONG_PATH_FLOAT: return "float";
    case PHONG_PATH_AUTO: break;
    }
    return "auto";
}

/* Bytes of one row of the region. */
static size_t region_row_bytes(const struct phong_scene *s)
{
    size_t ch = s->image.alpha ? 4 : 3;
    return (size_t)s->image.region[2] * ch * (s->image.bit_depth / 8);
}

size_t phong_image_bytes(const struct phong_scene *s)
{
    return region_row_bytes(s) * s->image.region[3];
}

/* The cheapest path that holds the bound: FLOAT wherever the float kernel
 * accepts the scene (phong__fctx_init decides from its conditioning). */
enum phong_path phong_choose_path(const struct phong_scene *s)
{
    struct phong__ctx x;
    phong__ctx_init(s, &x);
    struct phong__fctx f;
    return phong__fctx_init(&x, &f) ? PHONG_PATH_FLOAT : PHONG_PATH_DOUBLE;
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

struct job {
    const struct phong__ctx *x;
    const struct phong__out *o;
    bool use_float;  /* rows by the FLOAT kernel (fctx), its fallbacks by a DOUBLE one */
    bool use_dbatch; /* DOUBLE pixels by the batched kernel, else by the scalar loop */
    const struct phong__fctx *fctx;
    void *out;
    uint32_t row0, nrows; /* the region's rows [row0, row0 + nrows) */
    size_t stride;        /* bytes from one row of out to the next */
    unsigned tid, nthreads;
    uint64_t shaded;
    const atomic_int *cancel; /* NULL, or looked at before every row and chunk */
    uint32_t chunk;           /* columns per chunk of a span (UINT32_MAX without a flag) */
};

static bool cancelled(const struct job *jb)
{
    return jb->cancel && atomic_load_explicit(jb->cancel, memory_order_relaxed);
}

/* The DOUBLE path's pixels c0 .. c1 - 1 of row j, by the job's DOUBLE kernel. */
static uint64_t double_row(const struct job *jb, uint32_t j, uint32_t c0, uint32_t c1, void *row)
{
    if (jb->use_dbatch) return phong__render_row_dbatch(jb->x, jb->o, j, c0, c1, row);
    return phong__render_row_scalar(jb->x, jb->o, j, c0, c1, row);
}

/* The FLOAT path's pixels c0 .. c1 - 1 of row j: the float kernel renders
 * them and lists those it cannot certify, which the DOUBLE kernel then
 * renders again (gathered into batches: a lane each; the same bytes as the
 * scalar loop, which renders them where the batch does not). */
static uint64_t float_row(const struct job *jb, uint32_t j, uint32_t c0, uint32_t c1, void *row)
{
    struct phong__fallback fb;
    for (uint32_t c = c0; c < c1;) {
        fb.n = 0;
        c = phong__render_row_float(jb->fctx, jb->x, jb->o, j, c, c1, row, &fb);
        if (jb->use_dbatch) {
            phong__render_cols_dbatch(jb->x, jb->o, j, fb.col, fb.n, row);
        } else {
            for (uint32_t m = 0; m < fb.n; m++)
                phong__render_row_scalar(jb->x, jb->o, j, fb.col[m], fb.col[m] + 1, row);
        }
    }
    return c1 - c0;
}

static void *worker(void *arg)
{
    struct job *jb = arg;
    const struct phong__ctx *x = jb->x;
    const struct phong_image *im = &x->s->image;
    uint32_t rx = im->region[0], ry = im->region[1], rw = im->region[2];
    /* Rows interleaved over the threads: the sphere's rows are spread evenly. */
    for (uint32_t jj = jb->tid; jj < jb->nrows; jj += jb->nthreads) {
        if (cancelled(jb)) return NULL;
        uint32_t j = ry + jb->row0 + jj;
        void *row = (char *)jb->out + jb->stride * jj;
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
        /* under a flag, the span in chunks, so that a set flag is seen soon */
        for (uint32_t c0 = i0; c0 < i1;) {
            uint32_t c1 = i1 - c0 > jb->chunk ? c0 + jb->chunk : i1;
            if (c0 > i0 && cancelled(jb)) return NULL;
            if (jb->use_float) jb->shaded += float_row(jb, j, c0, c1, row);
            else jb->shaded += double_row(jb, j, c0, c1, row);
            c0 = c1;
        }
    }
    return NULL;
}

/* A task of a lent parallel for: the job of its index. */
static void job_task(void *arg, unsigned i) { worker((struct job *)arg + i); }

/* How many threads a render of nrows of the region takes, as ex allows.
 * Small jobs stay on the calling thread: splitting costs a wake-up (a lent
 * pool) or a thread's start and join (threads of our own), and below these
 * amounts of work that costs more than it saves (bench/RESULTS.md has the
 * single- and multi-thread rows behind them). Work counts the samples times
 * the lights that are not ambient. */
static unsigned split_threads(const struct phong__ctx *x, uint32_t nrows, const struct phong_exec *ex)
{
    const struct phong_image *im = &x->s->image;
    uint64_t work = (uint64_t)im->region[2] * nrows * im->samples * im->samples;
    unsigned T = ex->threads < 1 ? 1 : ex->threads;
    if (T > PHONG__MAXT) T = PHONG__MAXT;
    uint64_t lights = x->nfast > 1 ? (uint64_t)x->nfast : 1;
    if (work * lights < (ex->parallel_for ? PHONG__POOL_MIN_WORK : PHONG__THREAD_MIN_WORK)) T = 1;
    if (T > nrows) T = nrows ? nrows : 1;
    return T;
}

unsigned phong_render_threads(const struct phong_scene *s, const struct phong_exec *ex)
{
    static const struct phong_exec alone = {1, NULL, NULL, NULL};
    struct phong__ctx x;
    phong__ctx_init(s, &x);
    return split_threads(&x, s->image.region[3], ex ? ex : &alone);
}

/* The render itself: the region's rows [row0, row0 + nrows), row r at out +
 * (r - row0) * stride, with the tests' switches. */
static int render(const struct phong_scene *s, enum phong_path path, uint32_t row0, uint32_t nrows,
                  size_t stride, const struct phong_exec *ex, void *out, struct phong_render_info *info,
                  const struct phong__render_opts *opts)
{
    static const struct phong__render_opts none;
    if (!opts) opts = &none;
    struct phong__ctx x;
    phong__ctx_init(s, &x);
    phong__span_init(&x);
    if (opts->no_cull) x.cull = false;
    struct phong__out o;
    phong__out_init(s, &o);
    if (path == PHONG_PATH_AUTO) path = phong_choose_path(s);
    struct phong__fctx fx;
    bool use_float = path == PHONG_PATH_FLOAT && phong__fctx_init(&x, &fx);
    if (!use_float) path = PHONG_PATH_DOUBLE;
    /* the DOUBLE path (rows, or the float kernel's fallbacks) in batches
     * wherever that is faster (the same bytes) */
    bool use_dbatch = !opts->scalar_double && phong__dbatch_ok(&x);
    const struct phong_image *im = &s->image;
    bool lent = ex->parallel_for != NULL;
    unsigned T = split_threads(&x, nrows, ex);
    /* A lent pool gets more tasks than threads, so that a worker that joins
     * late (busy with another request) still finds a share; our own threads
     * get one lane each. The rows are interleaved over the tasks either way,
     * and the bytes do not depend on the split. */
    unsigned ntasks = T;
    if (lent && T > 1) {
        ntasks = 4 * T;
        if (ntasks > PHONG__MAXT) ntasks = PHONG__MAXT;
        if (ntasks > nrows) ntasks = nrows;
    }
    const atomic_int *cancel = opts->cancel ? opts->cancel : ex->cancel;
    /* the columns of a chunk are a multiple of 8 (whole batches of the float
     * kernel from 2 x 2 samples up, 8 lanes of the double one) */
    uint32_t chunk = UINT32_MAX;
    if (cancel) {
        uint64_t per = (uint64_t)im->samples * im->samples * (1u + (unsigned)x.n_active);
        uint64_t c = (opts->chunk_work ? opts->chunk_work : PHONG__CANCEL_CHUNK_WORK) / per;
        chunk = c < 8 ? 8 : c > UINT32_MAX ? UINT32_MAX / 8 * 8 : (uint32_t)(c / 8 * 8);
    }
    struct job jobs[PHONG__MAXT];
    for (unsigned t = 0; t < ntasks; t++)
        jobs[t] = (struct job){&x,     &o,     use_float, use_dbatch, &fx,   out,
                               row0,   nrows,  stride,    t,          ntasks, 0,
                               cancel, chunk};
    int rc = 0;
    if (lent && T > 1) {
        ex->parallel_for(ex->pool, ntasks, T, job_task, jobs);
    } else {
        pthread_t th[PHONG__MAXT];
        unsigned started = 0;
        for (unsigned t = 1; t < T; t++) {
            if (pthread_create(&th[t], NULL, worker, &jobs[t]) != 0) {
                rc = -1;
                break;
            }
            started = t;
        }
        worker(&jobs[0]);
        for (unsigned t = 1; t <= started; t++) pthread_join(th[t], NULL);
    }
    if (info) {
        info->path = path;
        info->pixels_shaded = 0;
        for (unsigned t = 0; t < ntasks; t++) info->pixels_shaded += jobs[t].shaded;
    }
    if (rc == 0 && cancel && atomic_load(cancel)) rc = PHONG_CANCELLED;
    return rc;
}

int phong__render_with(const struct phong_scene *s, enum phong_path path, unsigned nthreads, void *out,
                       struct phong_render_info *info, const struct phong__render_opts *opts)
{
    struct phong_exec ex = {nthreads, NULL, NULL, NULL};
    return render(s, path, 0, s->image.region[3], region_row_bytes(s), &ex, out, info, opts);
}

int phong_render_exec(const struct phong_scene *s, enum phong_path path, const struct phong_exec *ex,
                      void *out, struct phong_render_info *info)
{
    static const struct phong_exec alone = {1, NULL, NULL, NULL};
    return render(s, path, 0, s->image.region[3], region_row_bytes(s), ex ? ex : &alone, out, info,
                  NULL);
}

int phong_render_rows(const struct phong_scene *s, enum phong_path path, uint32_t row0,
                      uint32_t nrows, size_t stride, const struct phong_exec *ex, void *out,
                      struct phong_render_info *info)
{
    static const struct phong_exec alone = {1, NULL, NULL, NULL};
    uint32_t rh = s->image.region[3];
    size_t sample = s->image.bit_depth / 8;
    if (row0 > rh || nrows > rh - row0 || stride < region_row_bytes(s) || stride % sample ||
        (uintptr_t)out % sample)
        return -1;
    return render(s, path, row0, nrows, stride, ex ? ex : &alone, out, info, NULL);
}

int phong_render(const struct phong_scene *s, enum phong_path path, unsigned nthreads, void *out,
                 struct phong_render_info *info)
{
    return phong__render_with(s, path, nthreads, out, info, NULL);
}

int phong_render_cancellable(const struct phong_scene *s, enum phong_path path, unsigned nthreads,
                             void *out, struct phong_render_info *info, const atomic_int *cancel)
{
    struct phong__render_opts opts = {false, false, cancel, 0};
    return phong__render_with(s, path, nthreads, out, info, &opts);
}
