/* test_pipeline.c -- the render-and-encode pipeline (src/output/pipeline.c):
 * its blocks joined are its whole answer, for every format, block size,
 * pool and thread count; the PNG is pngout_encode of phong_render's pixels
 * and the EXR exrout_encode of the linear rows; a bad job is refused; and a
 * set flag stops every output within a bounded CPU time.
 *
 * CANCELLATION. One band (8192 x 128, the sphere filling the frame under an
 * orthographic camera, 16 x 16 samples, 64 point lights: far more work than
 * any machine does in the delay), for 8- and 16-bit PNG, EXR half and float,
 * each image.term, and 1e6 intensities; the flag is set after 20 ms and the
 * CPU time the whole process spends from then until the answer returns is
 * measured (CLOCK_PROCESS_CPUTIME_ID: every thread's, and not inflated by
 * waiting for a core on a loaded machine). The bound is 10 ms per thread
 * the answer may use (SLOWDOWN times that in a sanitizer build, whose every
 * instruction costs several). The figures are printed, and with CANCEL_FIGURES=FILE
 * written there as "key value" lines (make cancel-report puts them into
 * tests/RELIABILITY.md). */
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../testhelp.h"
#include "output/exr.h"
#include "output/intensities.h"
#include "output/pipeline.h"
#include "output/pngout.h"
#include "phong.h"
#include "scene.h" /* scene_term_material: what image.term does to the material */
#include "util/alloc.h"
#include "util/pool.h"

static void set3(double *d, double a, double b, double c)
{
    d[0] = a;
    d[1] = b;
    d[2] = c;
}

static double now(clockid_t c)
{
    struct timespec ts;
    clock_gettime(c, &ts);
    return (double)ts.tv_sec + ts.tv_nsec / 1e9;
}

#define MAXL 64
struct tscene {
    struct phong_scene s;
    struct phong_light l[MAXL + 1];
};

/* A lit sphere, w x h, k x k samples, an ambient light and nl point lights. */
static void scene(struct tscene *t, uint32_t w, uint32_t h, uint32_t k, unsigned nl)
{
    memset(t, 0, sizeof *t);
    struct phong_scene *s = &t->s;
    s->radius = 1;
    set3(s->material.ambient, 0.2, 0.2, 0.2);
    set3(s->material.diffuse, 0.8, 0.6, 0.4);
    set3(s->material.specular, 0.5, 0.5, 0.5);
    set3(s->material.emission, 0.01, 0.02, 0.03);
    s->material.shininess = 30;
    s->camera.projection = PHONG_PERSPECTIVE;
    set3(s->camera.eye, 0.3, 0.2, 4);
    set3(s->camera.up, 0, 1, 0);
    s->camera.fov = 40;
    s->specular_model = PHONG_MODEL_PHONG;
    s->local_viewer = true;
    s->image = (struct phong_image){w, h, {0.1, 0.1, 0.2}, k, 8, PHONG_ENCODING_SRGB, false, {0, 0, w, h}};
    t->l[0].type = PHONG_LIGHT_AMBIENT;
    set3(t->l[0].color, 0.2, 0.2, 0.2);
    for (unsigned i = 1; i <= nl; i++) {
        struct phong_light *l = &t->l[i];
        l->type = PHONG_LIGHT_POINT;
        set3(l->position, 3 + 0.1 * i, 3 - 0.05 * i, 3);
        set3(l->attenuation, 1, 0.05, 0);
        set3(l->diffuse, 1.0 / nl, 1.0 / nl, 1.0 / nl);
        set3(l->specular, 1.0 / nl, 1.0 / nl, 1.0 / nl);
    }
    s->lights = t->l;
    s->nlights = 1 + nl;
}

static struct pipeline_job job_of(const struct phong_scene *s, enum pipeline_format f, unsigned threads,
                                  struct pool *pool)
{
    struct pipeline_job j = pipeline_job_default();
    j.format = f;
    j.scene = s;
    j.threads = threads;
    j.pool = pool;
    return j;
}

/* The blocks of job joined (in a buffer of the C library's: free it with
 * free; the allocation failures injected into mem_alloc are the
 * pipeline's), with whether the length was known where pipeline.h says in
 * *length_ok. */
static enum pipeline_result stream(const struct pipeline_job *job, char **out, size_t *len, int *length_ok)
{
    *out = NULL;
    *len = 0;
    *length_ok = 1;
    struct pipeline *p;
    enum pipeline_result r = pipeline_open(job, &p);
    if (r != PIPELINE_DONE) return r;
    *length_ok &= pipeline_length(p) == PIPELINE_LENGTH_UNKNOWN;
    size_t cap = 0;
    struct pipeline_block b;
    int first = 1;
    while ((r = pipeline_next(p, &b)) == PIPELINE_BLOCK) {
        if (first && job->format != PIPELINE_INTENSITIES) *length_ok &= pipeline_length(p) != PIPELINE_LENGTH_UNKNOWN;
        first = 0;
        *length_ok &= b.len > 0 && b.len <= (job->block_bytes ? job->block_bytes : PIPELINE_BLOCK_BYTES) + 64 * 1024;
        if (*len + b.len > cap) {
            cap = (*len + b.len) * 2;
            char *np = realloc(*out, cap);
            if (!np) abort();
            *out = np;
        }
        memcpy(*out + *len, b.data, b.len);
        *len += b.len;
        mem_free(b.data);
    }
    if (r == PIPELINE_DONE) *length_ok &= pipeline_length(p) == *len;
    pipeline_close(p);
    return r;
}

/* Streamed and whole answers agree, and agree with the encoders fed the
 * core's pixels directly. */
static void test_blocks(struct pool *pool)
{
    static const size_t blocks[] = {1, 999, 0};
    int n = 0, bad = 0, lens = 1;
    for (int v = 0; v < 6; v++) {
        struct tscene t;
        scene(&t, 97 + 40 * v, 61 + 13 * v, 1 + v % 3, 2 + v);
        struct phong_image *im = &t.s.image;
        enum pipeline_format f = v < 3 ? PIPELINE_PNG : PIPELINE_EXR;
        im->bit_depth = f == PIPELINE_PNG ? (v % 2 ? 16 : 8) : (v % 2 ? 16 : 32);
        im->alpha = v % 3 == 1;
        if (v == 2 || v == 5) {
            uint32_t reg[4] = {10, 7, im->width - 20, im->height - 9};
            memcpy(im->region, reg, sizeof reg);
        }
        /* the encoders fed the core's pixels: what the answer must be */
        char *want = NULL;
        size_t wlen = 0;
        if (f == PIPELINE_PNG) {
            void *px = mem_alloc(phong_image_bytes(&t.s));
            phong_render(&t.s, PHONG_PATH_AUTO, px, NULL);
            struct pngout_image pim = {px, im->region[2], im->region[3], im->bit_depth, im->alpha,
                                       im->encoding == PHONG_ENCODING_SRGB};
            pngout_encode(&pim, NULL, &want, &wlen);
            mem_free(px);
        } else {
            size_t vals = (size_t)im->region[2] * im->region[3] * (im->alpha ? 4 : 3);
            double *lin = mem_alloc(vals * sizeof *lin);
            void *px = mem_alloc(vals * 4);
            struct phong_rows rows = {PHONG_OUTPUT_LINEAR, PHONG_PATH_AUTO, 0, im->region[3], 0, NULL};
            phong_render_rows(&t.s, &rows, lin, NULL);
            exrout_pack(lin, vals, im->bit_depth, px);
            struct exrout_image ei = {im->region[2], im->region[3], im->region[0], im->region[1], im->width,
                                      im->height, im->bit_depth, im->alpha, 1, NULL};
            exrout_encode(&ei, px, &want, &wlen);
            mem_free(lin);
            mem_free(px);
        }
        for (unsigned th = 1; th <= 3; th += 2)
            for (size_t bi = 0; bi < sizeof blocks / sizeof blocks[0]; bi++) {
                struct pipeline_job job = job_of(&t.s, f, th, th > 1 ? pool : NULL);
                job.block_bytes = blocks[bi];
                char *whole, *streamed;
                size_t l1, l2;
                int lok;
                enum pipeline_result r1 = pipeline_run(&job, &whole, &l1, NULL);
                enum pipeline_result r2 = stream(&job, &streamed, &l2, &lok);
                int ok = want && r1 == PIPELINE_DONE && r2 == PIPELINE_DONE && l1 == wlen && l2 == wlen &&
                         !memcmp(whole, want, wlen) && !memcmp(streamed, want, wlen);
                if (!ok) printf("# variant %d, %u threads, blocks %zu differ\n", v, th, blocks[bi]);
                bad += !ok;
                lens &= lok;
                n++;
                mem_free(whole);
                free(streamed);
            }
        mem_free(want);
    }
    checkf(bad == 0, "PNG and EXR: the blocks joined are the whole answer, and the encoders' bytes of the "
                     "core's pixels (%d of %d differ)", bad, n);
    check(lens, "the length is unknown before the first block, known from it on, the total at the end; "
                "no block is empty or far over its size");

    /* intensities, with and without terms */
    struct tscene t;
    scene(&t, 1, 1, 1, 3);
    size_t np = 150001;
    double(*pts)[3] = mem_alloc(np * sizeof *pts);
    for (size_t i = 0; i < np; i++) set3(pts[i], cos((double)i), sin((double)i), 0.5 - (double)i / np);
    bad = 0;
    n = 0;
    lens = 1;
    for (int terms = 0; terms < 2; terms++) {
        double(*rgb)[3] = mem_alloc(5 * np * sizeof *rgb);
        struct phong_terms tm = {rgb + np, rgb + 2 * np, rgb + 3 * np, rgb + 4 * np};
        phong_shade_points(&t.s, (const double(*)[3])pts, np, rgb, terms ? &tm : NULL, NULL);
        size_t wlen;
        char *want = intensities_to_json((const double(*)[3])rgb, np, terms ? &tm : NULL, &wlen);
        for (unsigned th = 1; th <= 3; th += 2)
            for (size_t bi = 0; bi < sizeof blocks / sizeof blocks[0]; bi++) {
                if (blocks[bi] == 1 && th == 1) continue; /* a block a triple: slow, nothing new */
                struct pipeline_job job = job_of(&t.s, PIPELINE_INTENSITIES, th, th > 1 ? pool : NULL);
                job.points = (const double(*)[3])pts;
                job.npoints = np;
                job.terms = terms;
                job.block_bytes = blocks[bi];
                /* each block shaded again (no numbers kept), and the
                 * numbers kept (within keep_bytes): the same text */
                for (int keep = 0; keep < 2; keep++) {
                    job.keep_bytes = keep ? SIZE_MAX : 0;
                    char *whole, *streamed;
                    size_t l1, l2;
                    int lok;
                    enum pipeline_result r1 = pipeline_run(&job, &whole, &l1, NULL);
                    enum pipeline_result r2 = stream(&job, &streamed, &l2, &lok);
                    int ok = want && r1 == PIPELINE_DONE && r2 == PIPELINE_DONE && l1 == wlen &&
                             l2 == wlen && !memcmp(whole, want, wlen) && !memcmp(streamed, want, wlen);
                    bad += !ok;
                    lens &= lok;
                    n++;
                    mem_free(whole);
                    free(streamed);
                }
            }
        mem_free(want);
        mem_free(rgb);
    }
    mem_free(pts);
    checkf(bad == 0, "intensities: the blocks joined are the whole answer, which is the one-thread "
                     "body of phong_shade_points' numbers (%d of %d differ)", bad, n);
    check(lens, "intensities: the length is known at the end, the blocks' total");

    /* a streamed answer holds its points and a window of pieces, never an
     * array of the numbers (terms: five triples a point) nor the text */
    scene(&t, 1, 1, 1, 3);
    np = 400000;
    pts = mem_alloc(np * sizeof *pts);
    for (size_t i = 0; i < np; i++) set3(pts[i], cos((double)i), sin((double)i), 0.5);
    struct pipeline_job job = job_of(&t.s, PIPELINE_INTENSITIES, 3, pool);
    job.points = (const double(*)[3])pts;
    job.npoints = np;
    job.terms = true;
    job.keep_bytes = np * 5 * 3 * sizeof(double) - 1; /* one byte short of the numbers */
    struct pipeline *p = NULL;
    size_t most = 0, total = 0;
    enum pipeline_result r = pipeline_open(&job, &p);
    struct pipeline_block b;
    while (p && (r = pipeline_next(p, &b)) == PIPELINE_BLOCK) {
        size_t m = pipeline_memory(p);
        most = m > most ? m : most;
        total += b.len;
        mem_free(b.data);
    }
    size_t pts_bytes = np * sizeof *pts;
    checkf(r == PIPELINE_DONE && most >= pts_bytes && most < pts_bytes + ((size_t)4 << 20) &&
               most < total / 5,
           "a streamed intensities answer of %zu bytes holds at most %zu (its points %zu + a window)",
           total, most, pts_bytes);
    pipeline_close(p);
    mem_free(pts);
}

/* A large PNG or EXR pulled block by block: kept whole (keep_bytes over the
 * file), not kept (0), or kept until the budget runs out halfway: the same
 * bytes as pipeline_run's, with 1 and 3 threads; not kept, the pipeline
 * holds far less than the file while it streams (a part's rows or a
 * chunk's, not the file), and pipeline_take gives the file only when it was
 * kept. */
static void test_streamed_images(struct pool *pool)
{
    int n = 0, bad = 0, small = 1, take = 1;
    for (int v = 0; v < 4; v++) {
        struct tscene t;
        /* PNG 8 and 16 bit (16 parts each), EXR half and float (64 chunks) */
        scene(&t, 1024, 1024, 1, 1);
        struct phong_image *im = &t.s.image;
        enum pipeline_format f = v < 2 ? PIPELINE_PNG : PIPELINE_EXR;
        im->bit_depth = v == 0 ? 8 : v == 3 ? 32 : 16;
        im->alpha = v % 2 == 1;
        struct pipeline_job job = job_of(&t.s, f, 1, NULL);
        char *whole;
        size_t wlen;
        if (pipeline_run(&job, &whole, &wlen, NULL) != PIPELINE_DONE) {
            bad++;
            continue;
        }
        const size_t keeps[] = {SIZE_MAX, 0, wlen / 2};
        for (unsigned th = 1; th <= 3; th += 2)
            for (unsigned ki = 0; ki < 3; ki++) {
                job = job_of(&t.s, f, th, th > 1 ? pool : NULL);
                job.keep_bytes = keeps[ki];
                struct pipeline *p;
                char *got = NULL;
                size_t len = 0, cap = 0, most = 0;
                int ok = pipeline_open(&job, &p) == PIPELINE_DONE && pipeline_prepare(p) == PIPELINE_DONE &&
                         pipeline_length(p) == wlen;
                if (ok && ki == 0) {
                    char *b;
                    size_t bl;
                    take &= pipeline_take(p, &b, &bl) && bl == wlen && !memcmp(b, whole, wlen);
                    mem_free(b);
                } else if (ok) {
                    char *b;
                    size_t bl;
                    take &= !pipeline_take(p, &b, &bl);
                    struct pipeline_block blk;
                    enum pipeline_result r;
                    while ((r = pipeline_next(p, &blk)) == PIPELINE_BLOCK) {
                        size_t m = pipeline_memory(p);
                        if (m > most) most = m;
                        if (len + blk.len > cap) {
                            cap = (len + blk.len) * 2;
                            char *np = realloc(got, cap);
                            if (!np) abort();
                            got = np;
                        }
                        memcpy(got + len, blk.data, blk.len);
                        len += blk.len;
                        mem_free(blk.data);
                    }
                    ok = r == PIPELINE_DONE && len == wlen && !memcmp(got, whole, wlen);
                }
                if (!ok) printf("# variant %d, %u threads, keep %zu: the streamed bytes differ\n", v, th, keeps[ki]);
                bad += !ok;
                n++;
                free(got);
                pipeline_close(p);
            }
        mem_free(whole);
        /* not kept, what the pipeline holds does not grow with the image:
         * the same width 4 times as tall holds as much (the EXR's offset
         * table, 8 bytes a chunk, aside) while its file is far larger */
        size_t most[2] = {0, 0}, flen[2] = {0, 0};
        for (int k = 0; k < 2; k++) {
            scene(&t, 1024, k ? 4096 : 1024, 1, 1);
            im->bit_depth = v == 0 ? 8 : v == 3 ? 32 : 16;
            im->alpha = v % 2 == 1;
            job = job_of(&t.s, f, 1, NULL);
            struct pipeline *p;
            struct pipeline_block blk;
            if (pipeline_open(&job, &p) != PIPELINE_DONE) continue;
            while (pipeline_next(p, &blk) == PIPELINE_BLOCK) {
                size_t m = pipeline_memory(p);
                if (m > most[k]) most[k] = m;
                flen[k] += blk.len;
                mem_free(blk.data);
            }
            pipeline_close(p);
        }
        if (!(most[1] <= most[0] + 64 * 1024 && flen[1] > 2 * flen[0] && most[0] > 0)) {
            printf("# variant %d: held %zu for a %zu-byte file, %zu for a %zu-byte one\n", v, most[0], flen[0],
                   most[1], flen[1]);
            small = 0;
        }
    }
    checkf(bad == 0, "large PNG 8/16 bit and EXR half/float, kept, not kept and half kept: the blocks are "
                     "pipeline_run's bytes (%d of %d differ)", bad, n);
    check(take, "pipeline_take gives the file exactly when it was kept");
    check(small, "not kept, what a streamed image holds does not grow with its height, its file does");
}

static void test_bad_jobs(void)
{
    struct tscene t;
    scene(&t, 8, 8, 1, 1);
    struct pipeline *p = (struct pipeline *)1;
    struct pipeline_job job = job_of(NULL, PIPELINE_PNG, 1, NULL);
    check(pipeline_open(&job, &p) == PIPELINE_BAD_JOB && p == NULL, "no scene: a bad job, no pipeline");
    job = job_of(&t.s, PIPELINE_INTENSITIES, 1, NULL);
    job.npoints = 3;
    check(pipeline_open(&job, &p) == PIPELINE_BAD_JOB, "points counted but none given: a bad job");
    job.npoints = 0;
    char *body;
    size_t len;
    check(pipeline_run(&job, &body, &len, NULL) == PIPELINE_DONE && len == 10 && !memcmp(body, "{\"rgb\":[]}", 10),
          "no points: {\"rgb\":[]}");
    mem_free(body);
    uint8_t px[8 * 8 * 3];
    job = job_of(&t.s, PIPELINE_INTENSITIES, 1, NULL);
    check(pipeline_render_rows(&job, 0, 1, px, 0, NULL) == PIPELINE_BAD_JOB,
          "the row stage of an intensities job: a bad job");
    atomic_int flag;
    atomic_init(&flag, 1);
    job = job_of(&t.s, PIPELINE_PNG, 1, NULL);
    job.cancel = &flag;
    check(pipeline_run(&job, &body, &len, NULL) == PIPELINE_CANCELLED && body == NULL && len == 0,
          "a flag set before: cancelled, no body");
    check(strcmp(pipeline_result_detail(PIPELINE_NO_EXR_LIBRARY),
                 "the OpenEXR library (libOpenEXRCore) could not be loaded") == 0,
          "the EXR library's failure has its detail");
}

/* Every allocation failing in turn, whole and streamed, for each format on
 * a pool: PIPELINE_DONE with the right bytes or PIPELINE_NO_MEMORY, never
 * anything else (leaks: the sanitizer build). */
static void test_no_memory(struct pool *pool)
{
    struct tscene t;
    scene(&t, 70, 50, 2, 2);
    double pts[40][3];
    for (int i = 0; i < 40; i++) set3(pts[i], 1, 0.1 * i, 0.5);
    static const enum pipeline_format fs[] = {PIPELINE_PNG, PIPELINE_EXR, PIPELINE_INTENSITIES};
    int clean = 1, sweeps = 0;
    for (size_t fi = 0; fi < 3; fi++) {
        struct pipeline_job job = job_of(&t.s, fs[fi], 2, pool);
        job.points = (const double(*)[3])pts;
        job.npoints = 40;
        job.terms = true;
        job.block_bytes = 500;
        t.s.image.bit_depth = fs[fi] == PIPELINE_EXR ? 16 : 8;
        char *want;
        size_t wlen;
        if (pipeline_run(&job, &want, &wlen, NULL) != PIPELINE_DONE) {
            clean = 0;
            continue;
        }
        for (int streamed = 0; streamed < 2; streamed++) {
            int k;
            for (k = 0; k < 400; k++) {
                char *got = NULL;
                size_t glen = 0;
                int lok;
                mem_fail_after(k);
                enum pipeline_result r = streamed ? stream(&job, &got, &glen, &lok)
                                                  : pipeline_run(&job, &got, &glen, NULL);
                mem_fail_after(-1);
                if (r == PIPELINE_DONE) {
                    clean &= glen == wlen && !memcmp(got, want, wlen);
                    if (streamed) free(got);
                    else mem_free(got);
                    break;
                }
                clean &= r == PIPELINE_NO_MEMORY;
                if (!clean) printf("# %s sweep %d: allocation %d failing gave %s\n", streamed ? "streamed" : "whole",
                                   (int)fi, k, pipeline_result_detail(r));
                if (streamed) free(got);
                else mem_free(got);
            }
            clean &= k < 400;
            sweeps++;
        }
        mem_free(want);
    }
    checkf(clean && sweeps == 6, "PNG, EXR and intensities, whole and streamed, every allocation failing in "
                                 "turn: the answer or PIPELINE_NO_MEMORY (%d sweeps)", sweeps);
}

/* ---- cancellation ---- */

/* how many times slower than the product build this build runs */
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define SLOWDOWN 4.0
#else
#define SLOWDOWN 1.0
#endif

static FILE *figures; /* CANCEL_FIGURES, or NULL */

static void figure(const char *key, double cpu)
{
    if (!figures) return;
    char k[96];
    size_t n = 0;
    for (const char *c = key; *c && n + 1 < sizeof k; c++) k[n++] = (*c == ' ' || *c == '-') ? '_' : *c;
    k[n] = '\0';
    fprintf(figures, "cancel_%s %.3f ms CPU after the flag\n", k, cpu * 1e3);
}

struct canceller {
    atomic_int *flag;
    double after;  /* seconds */
    double cpu_at; /* the process's CPU time when the flag was set */
};

static void *cancel_later(void *arg)
{
    struct canceller *c = arg;
    struct timespec ts = {0, (long)(c->after * 1e9)};
    nanosleep(&ts, NULL);
    c->cpu_at = now(CLOCK_PROCESS_CPUTIME_ID);
    atomic_store(c->flag, 1);
    return NULL;
}

/* The CPU seconds the process spent between the flag and the answer's
 * return, or -1 when the answer was not PIPELINE_CANCELLED. */
static double cancelled_cpu(const struct pipeline_job *job)
{
    atomic_int flag;
    atomic_init(&flag, 0);
    struct pipeline_job j = *job;
    j.cancel = &flag;
    struct canceller c = {&flag, 0.02, 0};
    pthread_t th;
    if (pthread_create(&th, NULL, cancel_later, &c) != 0) return -1;
    char *body = NULL;
    size_t len = 0;
    enum pipeline_result r = pipeline_run(&j, &body, &len, NULL);
    double end = now(CLOCK_PROCESS_CPUTIME_ID);
    pthread_join(th, NULL);
    mem_free(body);
    return r == PIPELINE_CANCELLED ? end - c.cpu_at : -1;
}

static void test_cancel(struct pool *pool)
{
    static struct tscene t;
    scene(&t, 8192, 128, 16, MAXL);
    struct phong_scene *s = &t.s;
    /* orthographic, the sphere filling the frame: every sample hits */
    s->camera.projection = PHONG_ORTHOGRAPHIC;
    set3(s->camera.eye, 0, 0, 5);
    s->camera.view_height = 0.2;
    const unsigned threads = 2;
    double worst = 0;
    struct {
        enum pipeline_format f;
        unsigned bits;
        const char *name;
    } outs[] = {{PIPELINE_PNG, 8, "8-bit PNG"},
                {PIPELINE_PNG, 16, "16-bit PNG"},
                {PIPELINE_EXR, 16, "EXR half"},
                {PIPELINE_EXR, 32, "EXR float"}};
    static const char *const terms[] = {"all", "emission", "ambient", "diffuse", "specular"};
    struct phong_material all = s->material;
    for (size_t o = 0; o < sizeof outs / sizeof outs[0]; o++)
        for (int term = SCENE_TERM_ALL; term <= SCENE_TERM_SPECULAR; term++) {
            s->image.bit_depth = outs[o].bits;
            s->material = all;
            scene_term_material((enum scene_term)term, &s->material);
            struct pipeline_job job = job_of(s, outs[o].f, threads, pool);
            double cpu = cancelled_cpu(&job);
            printf("# cancel %s, term %s (%s path): %.3f ms CPU after the flag\n", outs[o].name, terms[term],
                   outs[o].f == PIPELINE_PNG ? phong_path_name(phong_choose_path(s)) : "double", cpu * 1e3);
            checkf(cpu >= 0 && cpu < 0.010 * threads * SLOWDOWN,
                   "%s, term %s, one band on %u threads: cancelled, %.3f ms CPU after the flag "
                   "(bound %u x 10 ms x %g)", outs[o].name, terms[term], threads, cpu * 1e3, threads,
                   SLOWDOWN);
            if (cpu > worst) worst = cpu;
            char key[64];
            snprintf(key, sizeof key, "%s term %s", outs[o].name, terms[term]);
            figure(key, cpu);
        }
    s->material = all;
    size_t np = 1000000;
    double(*pts)[3] = mem_alloc(np * sizeof *pts);
    for (size_t i = 0; i < np; i++) set3(pts[i], 1 + (double)i / np, 0.5, 0.25);
    for (int tm = 0; tm < 2; tm++) {
        struct pipeline_job job = job_of(s, PIPELINE_INTENSITIES, threads, pool);
        job.points = (const double(*)[3])pts;
        job.npoints = np;
        job.terms = tm;
        double cpu = cancelled_cpu(&job);
        printf("# cancel 1e6 intensities%s: %.3f ms CPU after the flag\n", tm ? " with terms" : "", cpu * 1e3);
        checkf(cpu >= 0 && cpu < 0.010 * threads * SLOWDOWN,
               "1e6 intensities%s on %u threads: cancelled, %.3f ms CPU after the flag (bound %u x 10 ms x %g)",
               tm ? " with terms" : "", threads, cpu * 1e3, threads, SLOWDOWN);
        if (cpu > worst) worst = cpu;
        figure(tm ? "1e6 intensities with terms" : "1e6 intensities", cpu);
    }
    mem_free(pts);
    printf("# cancel: worst %.3f ms CPU after the flag, over every output\n", worst * 1e3);
    figure("worst", worst);
    if (figures)
        fprintf(figures, "how the process's CPU time (every thread) from the flag to the answer's return, "
                         "through the pipeline on %u threads of a pool: one band of 8192 x 128, the sphere "
                         "filling the frame (orthographic), 16^2 samples, 64 point lights; 1e6 points x 64 "
                         "lights; the flag set 20 ms in (test_pipeline.c); the 2 cores shared with other work\n", threads);
}

int main(void)
{
    mem_init_from_env();
    const char *fig = getenv("CANCEL_FIGURES");
    if (fig && (figures = fopen(fig, "w"))) {
        time_t tt = time(NULL);
        char date[32];
        strftime(date, sizeof date, "%Y-%m-%dT%H:%M:%SZ", gmtime(&tt));
        fprintf(figures, "date %s\nsuite test_pipeline.c (make cancel-report)\n", date);
    }
    struct pool *pool = pool_create(2);
    check(pool != NULL, "a pool of two workers");
    test_streamed_images(pool);
    test_bad_jobs();
    test_blocks(pool);
    test_no_memory(pool);
    test_cancel(pool);
    pool_destroy(pool);
    if (figures) fclose(figures);
    return test_report("test_pipeline");
}
