/* pipeline.c -- a scene to its encoded answer, block by block (see pipeline.h).
 *
 * Three stages, each a parallel for over the job's pool (util/pool.c, the
 * product's only fan-out), each task a range the core or an encoder works
 * on alone:
 *   - rows: render_split cuts a band of rows into contiguous ranges, more
 *     of them than threads so that a worker that joins late still finds a
 *     share, and the core renders each range (phong_render_rows);
 *   - PNG parts and EXR chunks: the encoders (pngout.c, exr.c) hand their
 *     parts or chunks to the pool, and each asks its rows of the row stage
 *     as it needs them, split over the pool again only when there are fewer
 *     parts than threads (a small image);
 *   - points and JSON pieces: ranges of points for the core
 *     (phong_shade_points), then ranges of triples for the printer
 *     (intensities.c's pieces).
 * Small work stays on the calling thread: a split costs a worker's wake-up,
 * and below SPLIT_MIN_WORK that costs more than it saves.
 */
#include "output/pipeline.h"

#include <pthread.h>
#include <string.h>
#include <time.h>

#include "output/exr.h"
#include "output/intensities.h"
#include "output/pngout.h"
#include "util/alloc.h"
#include "util/body.h"
#include "util/pool.h"

/* Samples x lights below which a band of rows stays on one thread of a
 * running pool (256^2 samples of one light), and below which a pool-less
 * process does not start one for the answer (2^20: starting threads costs
 * more than waking them). bench/RESULTS.md has the rows behind them. */
#define SPLIT_MIN_WORK 65536u
#define OWN_POOL_MIN_WORK 1048576u
/* Points: at least this many a thread, shaded in tasks of POINTS_TASK. */
#define POINTS_PER_THREAD 32768u
#define POINTS_TASK 16384u
#define MAX_TASKS 64u
#define MAX_WINDOW 16u /* JSON pieces printed at once when streaming */

/* What a row source hands back to the encoder to stop it. */
enum fill_stop { FILL_GO = 0, FILL_CANCELLED = 1 };

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + ts.tv_nsec / 1e9;
}

static bool is_set(const atomic_int *flag)
{
    return flag && atomic_load_explicit(flag, memory_order_relaxed);
}

const char *pipeline_result_detail(enum pipeline_result r)
{
    switch (r) {
    case PIPELINE_BLOCK: return "block";
    case PIPELINE_DONE: return "done";
    case PIPELINE_CANCELLED: return "cancelled";
    case PIPELINE_NO_MEMORY: return "out of memory";
    case PIPELINE_NO_EXR_LIBRARY: return "the OpenEXR library (libOpenEXRCore) could not be loaded";
    case PIPELINE_BAD_JOB: break;
    }
    return "bad job";
}

struct pipeline_job pipeline_job_default(void)
{
    struct pipeline_job j;
    memset(&j, 0, sizeof j);
    j.format = PIPELINE_PNG;
    j.path = PHONG_PATH_AUTO;
    j.threads = 1;
    return j;
}

/* ---- the row stage ---- */

struct rows_call {
    const struct phong_scene *s;
    struct phong_rows rows; /* the whole band */
    char *out;
    size_t stride;
    unsigned ntasks;
    _Atomic uint64_t shaded;
    _Atomic int path;
};

static void rows_task(void *arg, unsigned i)
{
    struct rows_call *rc = arg;
    uint32_t n = rc->rows.nrows;
    uint32_t a = (uint32_t)((uint64_t)n * i / rc->ntasks), b = (uint32_t)((uint64_t)n * (i + 1) / rc->ntasks);
    struct phong_rows r = rc->rows;
    r.row0 += a;
    r.nrows = b - a;
    struct phong_render_info info = {PHONG_PATH_AUTO, 0};
    /* rows the caller checked: PHONG_OK or PHONG_CANCELLED, which the flag tells */
    (void)phong_render_rows(rc->s, &r, rc->out + rc->stride * a, &info);
    atomic_fetch_add_explicit(&rc->shaded, info.pixels_shaded, memory_order_relaxed);
    atomic_store_explicit(&rc->path, (int)info.path, memory_order_relaxed);
}

/* The band rows asks for (checked), over up to threads threads of pool
 * when its work (per_row samples x lights a row) pays for a split. */
static enum pipeline_result render_split(const struct phong_scene *s, const struct phong_rows *rows,
                                         void *out, struct pool *pool, unsigned threads,
                                         uint64_t per_row, struct phong_render_info *info)
{
    unsigned T = threads < 1 ? 1 : threads > MAX_TASKS ? MAX_TASKS : threads;
    if (!pool || pool_workers(pool) == 0 || per_row * rows->nrows < SPLIT_MIN_WORK) T = 1;
    unsigned ntasks = T == 1 ? 1 : 4 * T;
    if (ntasks > MAX_TASKS) ntasks = MAX_TASKS;
    if (ntasks > rows->nrows) ntasks = rows->nrows ? rows->nrows : 1;
    size_t stride = rows->stride ? rows->stride : phong_row_bytes(s, rows->output);
    struct rows_call rc = {s, *rows, out, stride, ntasks, 0, (int)PHONG_PATH_DOUBLE};
    atomic_init(&rc.shaded, 0);
    atomic_init(&rc.path, (int)PHONG_PATH_DOUBLE);
    pool_for(pool, ntasks, T, rows_task, &rc);
    if (info) {
        info->path = (enum phong_path)atomic_load(&rc.path);
        info->pixels_shaded = atomic_load(&rc.shaded);
    }
    return is_set(rows->cancel) ? PIPELINE_CANCELLED : PIPELINE_DONE;
}

static bool rows_ok(const struct phong_scene *s, enum phong_output output, uint32_t row0, uint32_t nrows,
                    const void *out, size_t stride)
{
    size_t sample = output == PHONG_OUTPUT_LINEAR ? sizeof(double) : s->image.bit_depth / 8;
    uint32_t rh = s->image.region[3];
    size_t rb = phong_row_bytes(s, output);
    if (!stride) stride = rb;
    return row0 <= rh && nrows <= rh - row0 && stride >= rb && stride % sample == 0 &&
           (uintptr_t)out % sample == 0;
}

enum pipeline_result pipeline_render_rows(const struct pipeline_job *job, uint32_t row0,
                                          uint32_t nrows, void *out, size_t stride,
                                          struct phong_render_info *info)
{
    if (!job || !job->scene || job->format == PIPELINE_INTENSITIES) return PIPELINE_BAD_JOB;
    enum phong_output output = job->format == PIPELINE_EXR ? PHONG_OUTPUT_LINEAR : PHONG_OUTPUT_CODES;
    if (!rows_ok(job->scene, output, row0, nrows, out, stride)) return PIPELINE_BAD_JOB;
    enum phong_path path = job->path == PHONG_PATH_AUTO ? phong_choose_path(job->scene) : job->path;
    struct phong_rows rows = {output, path, row0, nrows, stride, job->cancel};
    return render_split(job->scene, &rows, out, job->pool, job->threads,
                        phong_render_work(job->scene, 1), info);
}

/* ---- the pipeline ---- */

enum stage { STAGE_START, STAGE_SLICES, STAGE_STREAM, STAGE_PIECES, STAGE_DONE, STAGE_FAILED };

/* A row source's rows (PNG codes, or EXR's linear doubles packed to half or
 * float), on whichever thread of the encoder asks. */
struct source {
    struct pipeline *p;
    bool split; /* fewer parts than threads: each band's rows over the pool too */
};

struct pipeline {
    struct pipeline_job job;
    struct pool *pool;  /* the job's, or own */
    struct pool *own;   /* made for this answer (pipeline_close joins it), or NULL */
    unsigned threads;   /* job.threads, 1 without a pool */
    enum stage stage;
    enum pipeline_result failure;
    enum phong_path path; /* PNG: chosen once for every band */
    uint64_t per_row;     /* samples x lights of a row */
    pthread_t caller;     /* the thread in pipeline_next now: its shading is timed */
    double own_shade;     /* seconds the caller spent making rows */
    double busy;          /* seconds spent in pipeline_next */
    _Atomic uint64_t shaded;
    _Atomic int used;     /* the path the core reports */
    /* PNG, EXR: the file, handed out in slices, or its encoder's stream */
    char *file;
    size_t len, pos;
    struct source src;           /* the streams' rows */
    struct pngout_stream *png;   /* STAGE_STREAM: the file a part at a time */
    struct exrout_stream *exr;   /* or a chunk at a time */
    /* intensities: the numbers, then the text's pieces */
    double (*buf)[3];
    struct phong_terms terms;
    struct intensities_doc doc;
    bool per_piece; /* streamed: each piece's points shaded when it is printed */
    size_t piece, npieces;
    struct pipeline_block window[MAX_WINDOW];
    unsigned wpos, wlen;
    size_t sent; /* bytes handed out so far */
};

static int fill_band(struct source *src, enum phong_output output, uint32_t y, uint32_t n, void *dst,
                     size_t stride)
{
    struct pipeline *p = src->p;
    bool own = pthread_equal(pthread_self(), p->caller);
    double t = own ? now() : 0;
    struct phong_rows rows = {output, p->path, y, n, stride, p->job.cancel};
    struct phong_render_info info = {PHONG_PATH_AUTO, 0};
    enum pipeline_result r = render_split(p->job.scene, &rows, dst, src->split ? p->pool : NULL,
                                          src->split ? p->threads : 1, p->per_row, &info);
    atomic_fetch_add(&p->shaded, info.pixels_shaded);
    atomic_store(&p->used, (int)info.path);
    if (own) p->own_shade += now() - t;
    return r == PIPELINE_CANCELLED ? FILL_CANCELLED : FILL_GO;
}

static int png_fill(void *ctx, uint32_t y, uint32_t n, void *dst, size_t stride)
{
    return fill_band(ctx, PHONG_OUTPUT_CODES, y, n, dst, stride);
}

/* EXR's rows: the core's doubles (in the lane's scratch), rounded once to
 * half or float. */
static int exr_fill(void *ctx, uint32_t y, uint32_t n, void *dst, size_t stride, void *scratch)
{
    struct source *src = ctx;
    const struct phong_image *im = &src->p->job.scene->image;
    size_t vals = (size_t)im->region[2] * (im->alpha ? 4 : 3);
    double *lin = scratch;
    int r = fill_band(src, PHONG_OUTPUT_LINEAR, y, n, lin, 0);
    if (r == FILL_GO)
        for (uint32_t k = 0; k < n; k++)
            exrout_pack(lin + vals * k, vals, im->bit_depth, (char *)dst + stride * k);
    return r;
}

static enum pipeline_result fail(struct pipeline *p, enum pipeline_result r)
{
    p->stage = STAGE_FAILED;
    p->failure = r;
    return r;
}

/* An encoder's answer other than success: the fill's stop, or no memory. */
static enum pipeline_result fill_result(int r)
{
    return r == FILL_CANCELLED ? PIPELINE_CANCELLED : PIPELINE_NO_MEMORY;
}

static enum pipeline_result make_png(struct pipeline *p)
{
    const struct phong_image *im = &p->job.scene->image;
    struct pngout_image pim = {NULL, im->region[2], im->region[3], im->bit_depth, im->alpha,
                               im->encoding == PHONG_ENCODING_SRGB};
    struct pngout_params pp = pngout_default_params(im->bit_depth);
    pp.threads = p->threads;
    pp.pool = p->pool;
    struct source src = {p, p->threads > 1 && pngout_parts(&pim, &pp) < p->threads};
    struct pngout_rows rows = {png_fill, &src};
    int r = pngout_encode_rows(&pim, &rows, &pp, &p->file, &p->len);
    if (r == 0 && is_set(p->job.cancel)) r = FILL_CANCELLED;
    return r == 0 ? PIPELINE_DONE : fill_result(r);
}

/* EXR's chunks: 16 rows each (ZIP's), compressed in turn by each lane */
#define EXR_CHUNK_ROWS 16u

static enum pipeline_result make_exr(struct pipeline *p)
{
    const struct phong_image *im = &p->job.scene->image;
    struct exrout_image ei = {im->region[2], im->region[3], im->region[0], im->region[1], im->width,
                              im->height, im->bit_depth, im->alpha, p->threads, p->pool};
    uint32_t chunks = (im->region[3] + EXR_CHUNK_ROWS - 1) / EXR_CHUNK_ROWS;
    struct source src = {p, p->threads > 1 && chunks < p->threads};
    struct exrout_rows rows = {exr_fill, &src, phong_row_bytes(p->job.scene, PHONG_OUTPUT_LINEAR)};
    int r = exrout_encode_rows(&ei, &rows, &p->file, &p->len);
    if (r == EXROUT_OK && is_set(p->job.cancel)) r = FILL_CANCELLED;
    if (r == EXROUT_OK) return PIPELINE_DONE;
    if (r == EXROUT_NO_LIBRARY) return PIPELINE_NO_EXR_LIBRARY;
    return r > 0 ? fill_result(r) : PIPELINE_NO_MEMORY;
}

/* The first pass of a pulled PNG or EXR (pipeline.h, pipeline_prepare):
 * every part or chunk encoded, their bytes kept within job.keep_bytes. Kept:
 * the file whole, sliced as pipeline_run's; else the encoder's stream,
 * which encodes each part or chunk again when its blocks are asked for,
 * its rows split over the pool (one part or chunk at a time). */
static enum pipeline_result open_stream(struct pipeline *p)
{
    const struct phong_image *im = &p->job.scene->image;
    size_t keep = p->job.keep_bytes;
    int r;
    p->src.p = p;
    if (p->job.format == PIPELINE_PNG) {
        struct pngout_image pim = {NULL, im->region[2], im->region[3], im->bit_depth, im->alpha,
                                   im->encoding == PHONG_ENCODING_SRGB};
        struct pngout_params pp = pngout_default_params(im->bit_depth);
        pp.threads = p->threads;
        pp.pool = p->pool;
        p->src.split = p->threads > 1 && pngout_parts(&pim, &pp) < p->threads;
        struct pngout_rows rows = {png_fill, &p->src};
        r = pngout_stream_open(&pim, &rows, &pp, keep, &p->png);
        if (r == 0 && is_set(p->job.cancel)) r = FILL_CANCELLED;
        if (r) return fill_result(r);
        p->len = pngout_stream_length(p->png);
    } else {
        struct exrout_image ei = {im->region[2], im->region[3], im->region[0], im->region[1], im->width,
                                  im->height, im->bit_depth, im->alpha, p->threads, p->pool};
        uint32_t chunks = (im->region[3] + EXR_CHUNK_ROWS - 1) / EXR_CHUNK_ROWS;
        p->src.split = p->threads > 1 && chunks < p->threads;
        struct exrout_rows rows = {exr_fill, &p->src, phong_row_bytes(p->job.scene, PHONG_OUTPUT_LINEAR)};
        r = exrout_stream_open(&ei, &rows, keep, &p->exr);
        if (r == EXROUT_OK && is_set(p->job.cancel)) r = FILL_CANCELLED;
        if (r == EXROUT_NO_LIBRARY) return PIPELINE_NO_EXR_LIBRARY;
        if (r) return r > 0 ? fill_result(r) : PIPELINE_NO_MEMORY;
        p->len = exrout_stream_length(p->exr);
    }
    bool kept = p->png ? pngout_stream_kept(p->png) : exrout_stream_kept(p->exr);
    if (kept) {
        struct body b;
        body_init(&b, SIZE_MAX - 1);
        r = body_reserve(&b, p->len, NULL) ? 0 : -1;
        if (!r) r = p->png ? pngout_stream_next(p->png, &b, SIZE_MAX) : exrout_stream_next(p->exr, &b, SIZE_MAX);
        pngout_stream_close(p->png);
        exrout_stream_close(p->exr);
        p->png = NULL;
        p->exr = NULL;
        if (r || b.len != p->len) {
            body_free(&b);
            return PIPELINE_NO_MEMORY;
        }
        p->file = body_take(&b, &p->len);
        p->stage = STAGE_SLICES;
        return PIPELINE_DONE;
    }
    /* one part or chunk at a time from here on: its rows over the pool */
    p->src.split = p->threads > 1;
    p->stage = STAGE_STREAM;
    return PIPELINE_DONE;
}

/* The next block of the encoder's stream: about block_bytes (a part's or a
 * chunk's encoding may take it past). */
static enum pipeline_result next_streamed(struct pipeline *p, struct pipeline_block *b)
{
    if (is_set(p->job.cancel)) return fail(p, PIPELINE_CANCELLED);
    struct body out;
    body_init(&out, SIZE_MAX - 1);
    int r = p->png ? pngout_stream_next(p->png, &out, p->job.block_bytes)
                   : exrout_stream_next(p->exr, &out, p->job.block_bytes);
    if (r == 0 && is_set(p->job.cancel)) r = FILL_CANCELLED;
    if (r) {
        body_free(&out);
        return fail(p, r > 0 ? fill_result(r) : PIPELINE_NO_MEMORY);
    }
    if (out.len == 0) {
        body_free(&out);
        if (p->sent != p->len) return fail(p, PIPELINE_NO_MEMORY); /* never: the length said */
        p->stage = STAGE_DONE;
        return PIPELINE_DONE;
    }
    b->data = body_take(&out, &b->len);
    return PIPELINE_BLOCK;
}

enum pipeline_result pipeline_prepare(struct pipeline *p)
{
    if (p->stage == STAGE_FAILED) return p->failure;
    if (p->stage != STAGE_START) return PIPELINE_DONE;
    double t = now();
    p->caller = pthread_self();
    enum pipeline_result r = PIPELINE_DONE;
    if (p->job.format != PIPELINE_INTENSITIES) {
        r = is_set(p->job.cancel) ? PIPELINE_CANCELLED : open_stream(p);
        if (r != PIPELINE_DONE) fail(p, r);
    }
    p->busy += now() - t;
    return r;
}

bool pipeline_take(struct pipeline *p, char **body, size_t *len)
{
    if (p->stage != STAGE_SLICES || p->pos != 0) return false;
    *body = p->file;
    *len = p->len;
    p->file = NULL;
    p->sent = p->pos = p->len;
    p->stage = STAGE_DONE;
    return true;
}

/* ---- the points ---- */

struct points_call {
    struct pipeline *p;
    size_t per_task;
    bool check;      /* shade into a scratch and keep nothing (check_points) */
    atomic_int oom;
};

/* A check's points at a time: the scratch of one task. */
#define CHECK_POINTS 2048u

static double (*offset(double (*a)[3], size_t k))[3]
{
    return a ? a + k : NULL;
}

static void points_task(void *arg, unsigned i)
{
    struct points_call *pc = arg;
    struct pipeline *p = pc->p;
    size_t n = p->job.npoints, a = pc->per_task * i, b = a + pc->per_task < n ? a + pc->per_task : n;
    if (a >= b || is_set(p->job.cancel)) return;
    if (pc->check) {
        size_t sets = p->job.terms ? 5 : 1, m = CHECK_POINTS;
        double(*num)[3] = mem_alloc(m * sets * sizeof *num);
        if (!num) {
            atomic_store(&pc->oom, 1);
            return;
        }
        struct phong_terms t = {num + m, num + 2 * m, num + 3 * m, num + 4 * m};
        (void)t;
        for (size_t j = a; j < b && !is_set(p->job.cancel); j += m) {
            size_t k = b - j < m ? b - j : m;
            (void)phong_shade_points(p->job.scene, p->job.points + j, k, num, NULL, p->job.cancel);
        }
        mem_free(num);
        return;
    }
    struct phong_terms t = {offset(p->terms.emission, a), offset(p->terms.ambient, a),
                            offset(p->terms.diffuse, a), offset(p->terms.specular, a)};
    (void)phong_shade_points(p->job.scene, p->job.points + a, b - a, p->buf + a,
                             p->job.terms ? &t : NULL, p->job.cancel);
}

/* The points over the pool from 2 x POINTS_PER_THREAD points on, in tasks
 * of POINTS_TASK (fewer, larger ones past MAX_TASKS * 16): into p->buf, or
 * (check) into each task's scratch, keeping nothing. */
static enum pipeline_result fan_points(struct pipeline *p, bool check)
{
    size_t n = p->job.npoints;
    double t = now();
    unsigned T = p->threads;
    if (n < 2 * (size_t)POINTS_PER_THREAD) T = 1;
    else if (T > n / POINTS_PER_THREAD) T = (unsigned)(n / POINTS_PER_THREAD);
    size_t per = T == 1 ? (n ? n : 1) : POINTS_TASK;
    if (n / per >= MAX_TASKS * 16) per = n / (MAX_TASKS * 16) + 1;
    unsigned ntasks = n ? (unsigned)((n + per - 1) / per) : 0;
    struct points_call pc = {p, per, check, 0};
    atomic_init(&pc.oom, 0);
    pool_for(T > 1 ? p->pool : NULL, ntasks, T, points_task, &pc);
    p->own_shade += now() - t;
    if (is_set(p->job.cancel)) return PIPELINE_CANCELLED;
    return atomic_load(&pc.oom) ? PIPELINE_NO_MEMORY : PIPELINE_DONE;
}

/* rgb (and the terms) of every point, over the pool from 2 x
 * POINTS_PER_THREAD points on. */
static enum pipeline_result shade_points(struct pipeline *p)
{
    size_t n = p->job.npoints, sets = p->job.terms ? 5 : 1;
    p->buf = n ? mem_calloc(n * sets, sizeof *p->buf) : NULL;
    if (n && !p->buf) return PIPELINE_NO_MEMORY;
    if (p->job.terms) {
        p->terms.emission = p->buf + n;
        p->terms.ambient = p->buf + 2 * n;
        p->terms.diffuse = p->buf + 3 * n;
        p->terms.specular = p->buf + 4 * n;
    }
    return fan_points(p, false);
}

/* Every point shaded once, as shade_points splits them, and nothing kept:
 * a streamed answer's work done before its first byte, under the job's
 * flag (its deadline), so that a request too large for it fails while it
 * can still be answered with a problem. The pieces shade their points
 * again when they are printed. */
static enum pipeline_result check_points(struct pipeline *p)
{
    return fan_points(p, true);
}

/* ---- open, next, close ---- */

enum pipeline_result pipeline_open(const struct pipeline_job *job, struct pipeline **out)
{
    *out = NULL;
    if (!job || !job->scene || (unsigned)job->format > PIPELINE_INTENSITIES ||
        (job->format == PIPELINE_INTENSITIES && job->npoints && !job->points))
        return PIPELINE_BAD_JOB;
    struct pipeline *p = mem_calloc(1, sizeof *p);
    if (!p) return PIPELINE_NO_MEMORY;
    p->job = *job;
    if (!p->job.block_bytes) p->job.block_bytes = PIPELINE_BLOCK_BYTES;
    p->threads = job->threads < 1 ? 1 : job->threads;
    p->pool = job->pool;
    atomic_init(&p->shaded, 0);
    atomic_init(&p->used, (int)PHONG_PATH_DOUBLE);
    p->path = PHONG_PATH_DOUBLE;
    bool large;
    if (job->format == PIPELINE_INTENSITIES) {
        large = job->npoints >= 2 * (size_t)POINTS_PER_THREAD;
    } else {
        p->per_row = phong_render_work(job->scene, 1);
        large = p->per_row * job->scene->image.region[3] >= OWN_POOL_MIN_WORK;
        if (job->format == PIPELINE_PNG)
            p->path = job->path == PHONG_PATH_AUTO ? phong_choose_path(job->scene) : job->path;
    }
    /* a pool-less process (the one-shot): threads of its own for an answer
     * large enough to pay for starting them; none if they cannot start */
    if (!p->pool && p->threads > 1 && large) p->pool = p->own = pool_create(p->threads - 1);
    if (!p->pool) p->threads = 1;
    p->stage = STAGE_START;
    *out = p;
    return PIPELINE_DONE;
}

/* The work before the first byte: the whole file (PNG, EXR), or the
 * numbers (intensities). */
static enum pipeline_result produce(struct pipeline *p)
{
    if (is_set(p->job.cancel)) return PIPELINE_CANCELLED;
    switch (p->job.format) {
    case PIPELINE_PNG: return make_png(p);
    case PIPELINE_EXR: return make_exr(p);
    case PIPELINE_INTENSITIES: return shade_points(p);
    }
    return PIPELINE_BAD_JOB;
}

/* A copy of the next slice of the file. */
static enum pipeline_result next_slice(struct pipeline *p, struct pipeline_block *b)
{
    if (p->pos >= p->len) {
        p->stage = STAGE_DONE;
        return PIPELINE_DONE;
    }
    size_t n = p->len - p->pos < p->job.block_bytes ? p->len - p->pos : p->job.block_bytes;
    b->data = mem_alloc(n);
    if (!b->data) return fail(p, PIPELINE_NO_MEMORY);
    memcpy(b->data, p->file + p->pos, n);
    b->len = n;
    p->pos += n;
    return PIPELINE_BLOCK;
}

struct window_call {
    struct pipeline *p;
    atomic_int oom;
};

static void piece_task(void *arg, unsigned i)
{
    struct window_call *wc = arg;
    struct pipeline *p = wc->p;
    if (is_set(p->job.cancel)) return;
    size_t k = p->piece + i;
    char *buf = mem_alloc(intensities_piece_room(&p->doc, k));
    if (!buf) {
        atomic_store(&wc->oom, 1);
        return;
    }
    if (!p->per_piece) {
        p->window[i].data = buf;
        p->window[i].len = intensities_piece(&p->doc, k, buf);
        return;
    }
    /* the piece's points, shaded now (rgb and every term: the same
     * numbers as one call over all the points), only its set printed */
    size_t a, b, set = intensities_piece_span(&p->doc, k, &a, &b), m = b - a;
    double(*num)[3] = NULL;
    if (m) {
        size_t sets = p->job.terms ? 5 : 1;
        num = mem_alloc(m * sets * sizeof *num);
        if (!num) {
            mem_free(buf);
            atomic_store(&wc->oom, 1);
            return;
        }
        struct phong_terms t = {num + m, num + 2 * m, num + 3 * m, num + 4 * m};
        bool own = pthread_equal(pthread_self(), p->caller);
        double t0 = own ? now() : 0;
        (void)phong_shade_points(p->job.scene, p->job.points + a, m, num,
                                 p->job.terms && set > 0 ? &t : NULL, p->job.cancel);
        if (own) p->own_shade += now() - t0;
    }
    p->window[i].data = buf;
    p->window[i].len = intensities_piece_from(&p->doc, k, num ? (const double(*)[3])(num + set * m) : NULL, buf);
    mem_free(num);
}

/* The next JSON piece: printed a window at a time, on the pool. */
static enum pipeline_result next_piece(struct pipeline *p, struct pipeline_block *b)
{
    for (;;) {
        if (p->wpos < p->wlen) {
            struct pipeline_block *w = &p->window[p->wpos++];
            if (!w->len) { /* an empty piece (none has no text: defensive) */
                mem_free(w->data);
                continue;
            }
            *b = *w;
            *w = (struct pipeline_block){NULL, 0};
            return PIPELINE_BLOCK;
        }
        if (p->piece >= p->npieces) {
            p->stage = STAGE_DONE;
            return PIPELINE_DONE;
        }
        if (is_set(p->job.cancel)) return fail(p, PIPELINE_CANCELLED);
        size_t left = p->npieces - p->piece;
        unsigned W = p->threads < MAX_WINDOW ? p->threads : MAX_WINDOW;
        if (W > left) W = (unsigned)left;
        struct window_call wc = {p, 0};
        atomic_init(&wc.oom, 0);
        memset(p->window, 0, sizeof p->window);
        pool_for(W > 1 ? p->pool : NULL, W, W, piece_task, &wc);
        p->piece += W;
        p->wpos = 0;
        p->wlen = W;
        if (atomic_load(&wc.oom)) return fail(p, PIPELINE_NO_MEMORY);
        if (is_set(p->job.cancel)) return fail(p, PIPELINE_CANCELLED);
    }
}

static enum pipeline_result next_block(struct pipeline *p, struct pipeline_block *b)
{
    switch (p->stage) {
    case STAGE_START: {
        size_t sets = p->job.terms ? 5 : 1;
        if (p->job.format == PIPELINE_INTENSITIES && p->job.npoints &&
            p->job.npoints <= p->job.keep_bytes / (sets * sizeof *p->buf)) {
            /* Streamed, the numbers within keep_bytes: shaded once (under
             * the flag, as below) and printed from the array */
            enum pipeline_result r = shade_points(p);
            if (r != PIPELINE_DONE) return fail(p, r);
            size_t per = p->job.block_bytes / 60;
            intensities_doc_init(&p->doc, (const double(*)[3])p->buf, p->job.npoints,
                                 p->job.terms ? &p->terms : NULL, per ? per : 1);
            p->npieces = intensities_doc_pieces(&p->doc);
            p->stage = STAGE_PIECES;
            return next_piece(p, b);
        }
        if (p->job.format == PIPELINE_INTENSITIES) {
            /* Streamed: no array of the numbers is made; every point is
             * shaded once first (the work, under the flag: a deadline
             * fails here, before any byte), then each piece shades its
             * own points when it is printed (the text is set by set, so
             * once per set: the price of holding blocks, not the
             * answer's numbers).
             * Pieces of about block_bytes: a triple prints to at most
             * 3 * 25 + 5 bytes, usually some 60 */
            enum pipeline_result c = check_points(p);
            if (c != PIPELINE_DONE) return fail(p, c);
            static double no_numbers[1][3]; /* marks the sets as not empty */
            struct phong_terms marks = {no_numbers, no_numbers, no_numbers, no_numbers};
            size_t per = p->job.block_bytes / 60;
            p->per_piece = true;
            intensities_doc_init(&p->doc, (const double(*)[3])no_numbers, p->job.npoints,
                                 p->job.terms ? &marks : NULL, per ? per : 1);
            p->npieces = intensities_doc_pieces(&p->doc);
            p->stage = STAGE_PIECES;
            return next_piece(p, b);
        }
        /* PNG, EXR: the first pass, then the kept file or the stream */
        enum pipeline_result r = is_set(p->job.cancel) ? PIPELINE_CANCELLED : open_stream(p);
        if (r != PIPELINE_DONE) return fail(p, r);
        return p->stage == STAGE_SLICES ? next_slice(p, b) : next_streamed(p, b);
    }
    case STAGE_SLICES: return next_slice(p, b);
    case STAGE_STREAM: return next_streamed(p, b);
    case STAGE_PIECES: return next_piece(p, b);
    case STAGE_DONE: return PIPELINE_DONE;
    case STAGE_FAILED: break;
    }
    return p->failure;
}

enum pipeline_result pipeline_next(struct pipeline *p, struct pipeline_block *block)
{
    *block = (struct pipeline_block){NULL, 0};
    double t = now();
    p->caller = pthread_self();
    enum pipeline_result r = next_block(p, block);
    if (r == PIPELINE_BLOCK) p->sent += block->len;
    p->busy += now() - t;
    return r;
}

size_t pipeline_length(const struct pipeline *p)
{
    if (p->job.format == PIPELINE_INTENSITIES)
        return p->stage == STAGE_DONE ? p->sent : PIPELINE_LENGTH_UNKNOWN;
    return p->stage == STAGE_SLICES || p->stage == STAGE_STREAM || p->stage == STAGE_DONE
               ? p->len
               : PIPELINE_LENGTH_UNKNOWN;
}

size_t pipeline_memory(const struct pipeline *p)
{
    size_t n = sizeof *p + (p->file ? p->len : 0);
    if (p->png) n += pngout_stream_memory(p->png);
    if (p->exr) n += exrout_stream_memory(p->exr);
    if (p->job.format == PIPELINE_INTENSITIES) {
        n += p->job.npoints * sizeof *p->job.points;
        if (p->buf) n += p->job.npoints * (p->job.terms ? 5 : 1) * sizeof *p->buf;
        for (unsigned i = p->wpos; i < p->wlen; i++)
            n += p->window[i].data ? intensities_piece_room(&p->doc, p->piece - p->wlen + i) : 0;
    }
    return n;
}

const char *pipeline_content_type(const struct pipeline *p)
{
    switch (p->job.format) {
    case PIPELINE_EXR: return "image/x-exr";
    case PIPELINE_INTENSITIES: return "application/json";
    case PIPELINE_PNG: break;
    }
    return "image/png";
}

void pipeline_stats(const struct pipeline *p, struct pipeline_stats *st)
{
    st->path = p->job.format == PIPELINE_PNG ? (enum phong_path)atomic_load(&p->used) : PHONG_PATH_DOUBLE;
    if (p->job.format == PIPELINE_PNG && p->stage == STAGE_START) st->path = p->path;
    st->pixels_shaded = atomic_load(&p->shaded);
    st->shade_seconds = p->own_shade;
    st->encode_seconds = p->busy > p->own_shade ? p->busy - p->own_shade : 0;
}

void pipeline_close(struct pipeline *p)
{
    if (!p) return;
    for (unsigned i = p->wpos; i < p->wlen; i++) mem_free(p->window[i].data);
    mem_free(p->file);
    pngout_stream_close(p->png);
    exrout_stream_close(p->exr);
    mem_free(p->buf);
    pool_destroy(p->own);
    mem_free(p);
}

enum pipeline_result pipeline_run(const struct pipeline_job *job, char **body, size_t *len,
                                  struct pipeline_stats *st)
{
    *body = NULL;
    *len = 0;
    struct pipeline *p;
    enum pipeline_result r = pipeline_open(job, &p);
    if (r != PIPELINE_DONE) return r;
    double t = now();
    p->caller = pthread_self();
    /* the same bytes as the blocks joined, without cutting them */
    r = produce(p);
    if (r == PIPELINE_DONE && job->format == PIPELINE_INTENSITIES) {
        p->file = intensities_to_json_mt((const double(*)[3])p->buf, job->npoints,
                                         job->terms ? &p->terms : NULL, p->threads, p->pool,
                                         job->cancel, &p->len);
        if (!p->file) r = is_set(job->cancel) ? PIPELINE_CANCELLED : PIPELINE_NO_MEMORY;
    }
    p->busy += now() - t;
    if (r == PIPELINE_DONE) {
        *body = p->file;
        *len = p->len;
        p->file = NULL;
        p->stage = STAGE_DONE;
        p->sent = *len;
    }
    if (st) pipeline_stats(p, st);
    pipeline_close(p);
    return r;
}
