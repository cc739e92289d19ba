/* pipeline.h -- one answer, from a validated scene to its encoded bytes,
 * handed out block by block: rows (or points) in, encoded blocks out.
 *
 * The one place where a render or an intensities request meets the threads:
 * it shades with the core (phong.h, whose kernels know nothing of threads)
 * over the pool it is given (util/pool.h, the product's only fan-out), and
 * encodes with pngout.h, exr.h or intensities.h. The service parses, builds
 * a job, and either takes the whole answer (pipeline_run) or pulls it block
 * by block to stream it (pipeline_open / pipeline_next / pipeline_close).
 *
 * USAGE
 *
 *   struct pipeline_job job = pipeline_job_default();
 *   job.format = PIPELINE_PNG;          // or PIPELINE_EXR, PIPELINE_INTENSITIES
 *   job.scene = &sc.core;               // validated (scene.h); outlives the pipeline
 *   job.threads = 4; job.pool = pool;   // the request's budget and whose threads
 *   job.cancel = &flag;                 // a deadline, a client gone: may be NULL
 *
 *   // the whole answer at once:
 *   char *body; size_t len; struct pipeline_stats st;
 *   enum pipeline_result r = pipeline_run(&job, &body, &len, &st);
 *   if (r == PIPELINE_DONE) { send(body, len); mem_free(body); }
 *
 *   // or streamed, with memory bounded by blocks:
 *   struct pipeline *p;
 *   if (pipeline_open(&job, &p) != PIPELINE_DONE) ...   // bad job or out of memory
 *   struct pipeline_block b;
 *   while ((r = pipeline_next(p, &b)) == PIPELINE_BLOCK) {
 *       send(b.data, b.len);                // b.data is the caller's now
 *       mem_free(b.data);
 *   }
 *   // r is PIPELINE_DONE (the answer is complete) or the reason it is not
 *   pipeline_stats(p, &st);
 *   pipeline_close(p);
 *
 * PULL, NOT PUSH. The work is done inside pipeline_next(), on the thread that
 * calls it and on the job's pool: a block is made when it is asked for, and
 * not before (beyond what the format forces, below). A caller that must not
 * compute on its own thread (an HTTP I/O thread) calls pipeline_next() from a
 * compute thread and hands the blocks over; a slow client is a producer that
 * simply does not ask for the next block yet, so nothing piles up. Calls on
 * one pipeline must not overlap; which thread makes each call does not
 * matter. Different pipelines are independent (any number at once, sharing
 * one pool).
 *
 * BLOCKS. Each block is mem_alloc'd (util/alloc.h) and owned by the caller
 * from the moment pipeline_next() returns it: free it with mem_free, keep it,
 * queue it. Blocks are about job.block_bytes (a hint, never 0 bytes); their
 * concatenation is the answer, byte for byte the one pipeline_run() gives,
 * whatever the block size, the threads or the pool.
 *
 * WHAT EACH FORMAT HOLDS IN MEMORY. Never the image's pixels: rows are
 * rendered into per-part bands (PNG) or per-chunk bands (EXR) and encoded
 * while they are in the cache. But PNG's one IDAT chunk and EXR's chunk
 * offset table both record lengths before the data they describe, so the
 * bytes of those two formats (which must stay today's: ETags, golden files)
 * can only start once every part is compressed: the first pipeline_next()
 * (or pipeline_prepare()) renders and compresses the whole image, keeping
 * the compressed parts (PNG) or chunks (EXR) while they take at most
 * job.keep_bytes. Kept, the blocks are cut from the file. Past it nothing
 * is kept but each part's or chunk's length, and each block renders and
 * compresses its part's rows or its chunks again when it is asked for (the
 * same bytes: the encoders' parts and chunks are fixed by the image, not by
 * the threads): twice the work, for a bound of a part's rows or a chunk,
 * not the file. pipeline_run makes the file once. Intensities stream
 * for real, with no array of the numbers: the text is set by set (rgb, then
 * each term over every point), so each block's points are shaded when it is
 * printed, a window of blocks at a time on the pool. Before the first
 * block every point is shaded once with nothing kept (the work under the
 * job's flag, so that a deadline fails the answer while it can still be a
 * problem), then once for each set it is printed in: twice without terms,
 * six times with. The memory is the job's points and the window. pipeline_run shades once and prints the whole (the same
 * bytes: a point's numbers do not depend on what it is shaded with).
 *
 * LENGTH. pipeline_length() gives the answer's total size once it is known:
 * for PNG and EXR from the first block (or pipeline_prepare) on
 * (PIPELINE_LENGTH_UNKNOWN before),
 * for intensities only after PIPELINE_DONE. A streaming HTTP layer sends
 * Content-Length when it is known by the time the headers go, else chunked.
 *
 * FAILURE. pipeline_next() returns PIPELINE_BLOCK or PIPELINE_DONE, or one of
 * the failures below, and then returns that same failure on every later
 * call (no more blocks). A failure after blocks were handed out means the
 * answer is truncated: a streaming caller must abort the response (close the
 * connection, no terminating chunk), never let it pass as complete.
 * PIPELINE_CANCELLED: *job.cancel was set; every task has stopped when it
 * returns (the core looks at the flag per chunk of work, within well under
 * 10 ms on every path).
 *
 * THREADS. job.threads is the request's budget, the caller's thread
 * included: rows, points, PNG parts, EXR chunks and JSON printing all use at
 * most that many of the pool's threads at once. Small work stays on the
 * calling thread, where waking a worker costs more than it saves. With
 * job.pool NULL and job.threads > 1 (a process that keeps no pool: the
 * one-shot `phong render`), pipeline_open makes a pool of its own for this
 * answer when the work is large enough to pay for starting threads, and
 * pipeline_close joins it; otherwise everything runs on the calling thread.
 * Threads are only ever started by util/pool.c.
 *
 * This header is the stable interface for the streaming HTTP layer (issue
 * 22); a change to it is noted here: pipeline_memory() added (the
 * streaming layer charges a stream's memory to --max-answer-memory);
 * keep_bytes extended to PNG and EXR, pipeline_prepare() and
 * pipeline_take() added (the handler makes an image whole when it fits and
 * streams it otherwise). The
 * handler can hand a render's or intensities' pipeline to that layer
 * instead of running it: service/handler.h, handler_env.stream and handler_response.stream.
 */
#ifndef PHONGD_PIPELINE_H
#define PHONGD_PIPELINE_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "phong.h"

struct pool; /* util/pool.h */

enum pipeline_format {
    PIPELINE_PNG,        /* image/png: 8 or 16 bit (scene->image.bit_depth) */
    PIPELINE_EXR,        /* image/x-exr: half (bit_depth 16) or float (32) */
    PIPELINE_INTENSITIES /* application/json: {"rgb":[...]} (and "terms") */
};

enum pipeline_result {
    PIPELINE_BLOCK,          /* pipeline_next: *block holds the next block */
    PIPELINE_DONE,           /* no more blocks: the answer is complete (pipeline_open,
                                pipeline_run: success) */
    PIPELINE_CANCELLED,      /* *job.cancel was set: no answer (the deadline's 503) */
    PIPELINE_NO_MEMORY,      /* out of memory: no answer (500) */
    PIPELINE_NO_EXR_LIBRARY, /* OpenEXRCore could not be loaded (500 at /image/format) */
    PIPELINE_BAD_JOB         /* a job this header does not allow (a bug in the caller) */
};

/* "block", "done", "cancelled", "out of memory", "the OpenEXR library
 * (libOpenEXRCore) could not be loaded", "bad job": for a problem's detail. */
const char *pipeline_result_detail(enum pipeline_result r);

struct pipeline_job {
    enum pipeline_format format;
    const struct phong_scene *scene; /* validated; must outlive the pipeline */
    enum phong_path path;            /* PNG: PHONG_PATH_AUTO or a forced path (benchmarks);
                                        EXR and intensities ignore it */
    const double (*points)[3];       /* PIPELINE_INTENSITIES: npoints of them, outlive the
                                        pipeline */
    size_t npoints;
    bool terms;                      /* PIPELINE_INTENSITIES: print "terms" too */
    unsigned threads;                /* the request's thread budget, the caller's included
                                        (0 = 1) */
    struct pool *pool;               /* whose threads (NULL: the calling thread alone) */
    const atomic_int *cancel;        /* NULL, or a flag any thread may set */
    size_t block_bytes;              /* the blocks' size hint (0: PIPELINE_BLOCK_BYTES) */
    size_t keep_bytes;               /* pulled with pipeline_next: PIPELINE_INTENSITIES,
                                        the numbers (24 bytes a point a set) are shaded
                                        once and kept while they take at most this many
                                        bytes; past it none is kept, and each block shades
                                        its points again as it is printed. PNG, EXR: the
                                        compressed file is kept while it takes at most
                                        this; past it each block is rendered and
                                        compressed again (WHAT EACH FORMAT HOLDS). 0:
                                        never kept */
};

#define PIPELINE_BLOCK_BYTES ((size_t)64 * 1024)
#define PIPELINE_LENGTH_UNKNOWN SIZE_MAX

/* PIPELINE_PNG, every pointer NULL, PHONG_PATH_AUTO, 1 thread, no pool, no
 * flag, the default block size. */
struct pipeline_job pipeline_job_default(void);

/* One encoded block: len >= 1 bytes at data, mem_alloc'd, the caller's. */
struct pipeline_block {
    char *data;
    size_t len;
};

/* What an answer cost, for Server-Timing and /metrics: valid at any time,
 * complete after PIPELINE_DONE. */
struct pipeline_stats {
    enum phong_path path;   /* the path the core used (PNG; DOUBLE for EXR, intensities) */
    uint64_t pixels_shaded; /* pixels whose rays were traced (0 for intensities) */
    double shade_seconds;   /* wall time the calling thread spent shading */
    double encode_seconds;  /* wall time it spent in pipeline_next otherwise */
};

struct pipeline;

/* Checks job and prepares the pipeline (no shading yet): PIPELINE_DONE with
 * *out set, PIPELINE_BAD_JOB or PIPELINE_NO_MEMORY with *out NULL. job is
 * copied; what it points to is not. */
enum pipeline_result pipeline_open(const struct pipeline_job *job, struct pipeline **out);

/* The next block (see the top): PIPELINE_BLOCK with *block filled, else
 * PIPELINE_DONE or a failure, with *block = {NULL, 0}. */
enum pipeline_result pipeline_next(struct pipeline *p, struct pipeline_block *block);

/* PNG and EXR: the work before the first byte (the first pass above),
 * done now, under the job's flag, on the calling thread and the job's pool;
 * the first pipeline_next() does it when this was not called. PIPELINE_DONE,
 * or the failure pipeline_next() would give (and gives from then on). A
 * no-op for intensities and after the first call. */
enum pipeline_result pipeline_prepare(struct pipeline *p);

/* After pipeline_prepare, when the file was kept whole (it fit
 * job.keep_bytes): moves it to the caller (mem_alloc'd, *len bytes; the
 * bytes pipeline_run gives) and returns true; the pipeline is then done.
 * false otherwise (the file is to be pulled block by block). */
bool pipeline_take(struct pipeline *p, char **body, size_t *len);

/* The answer's total bytes, or PIPELINE_LENGTH_UNKNOWN (see LENGTH). */
size_t pipeline_length(const struct pipeline *p);

/* The bytes the pipeline holds now, with the points it reads (the job's,
 * which the caller keeps): the file (PNG, EXR), or the numbers and the
 * window of printed pieces (intensities); not the blocks handed out. For a
 * streaming caller's memory bound: after the first block it changes only
 * by the window. */
size_t pipeline_memory(const struct pipeline *p);

/* The content type of the answer: "image/png", "image/x-exr",
 * "application/json" (static storage). */
const char *pipeline_content_type(const struct pipeline *p);

void pipeline_stats(const struct pipeline *p, struct pipeline_stats *st);

/* Frees the pipeline, whether or not it was drained (the blocks already
 * handed out stay the caller's). NULL is a no-op. */
void pipeline_close(struct pipeline *p);

/* The pixels a PNG or EXR answer is encoded from, without the encoding: the
 * rows [row0, row0 + nrows) of the region (row0 counted from the region's
 * top), row r at out + (r - row0) * stride (0: the rows packed), written as
 * the core writes them (phong.h, phong_render_rows): for PIPELINE_PNG the
 * bit_depth codes, for PIPELINE_EXR the linear doubles. Split over
 * job->pool (never a pool of its own: NULL runs on the calling thread) as
 * the answer would be; the bytes do not depend on the split. For the
 * encoders' row sources, tests and benchmarks. Returns PIPELINE_DONE,
 * PIPELINE_CANCELLED, or PIPELINE_BAD_JOB (intensities; rows outside the
 * region; a stride short of a row or not a multiple of the sample size;
 * nothing written). info may be NULL. */
enum pipeline_result pipeline_render_rows(const struct pipeline_job *job, uint32_t row0,
                                          uint32_t nrows, void *out, size_t stride,
                                          struct phong_render_info *info);

/* The whole answer: pipeline_open, pipeline_next until done, joined into one
 * mem_alloc'd buffer in *body (*len bytes; the caller frees it). Returns
 * PIPELINE_DONE, or the failure with *body NULL and *len 0. st may be NULL. */
enum pipeline_result pipeline_run(const struct pipeline_job *job, char **body, size_t *len,
                                  struct pipeline_stats *st);

#endif
