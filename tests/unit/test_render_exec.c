/* test_render_exec.c -- the pipeline's row stage (pipeline_render_rows,
 * src/output/pipeline.c) over a pool: the bytes are phong_render's on one
 * thread whatever the pool, the width and the load; a render from 256^2
 * samples up is really split (the pool's workers run some of its tasks), a
 * smaller one is not; and a pool whose workers are all busy still finishes
 * the render. phong_render_rows (src/core/phong.c): any cut of the region
 * into row ranges, written at any stride, on the caller or split over a
 * pool, gives phong_render's rows and leaves the bytes between them. */
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "../testhelp.h"
#include "output/pipeline.h"
#include "phong.h"
#include "util/alloc.h"
#include "util/pool.h"

static void set3(double *d, double a, double b, double c)
{
    d[0] = a;
    d[1] = b;
    d[2] = c;
}

struct tscene {
    struct phong_scene s;
    struct phong_light l[4];
};

/* A lit sphere: an ambient light, a point light and a spot, w x h, k x k samples. */
static void scene(struct tscene *t, uint32_t w, uint32_t h, uint32_t k, uint32_t bits, bool alpha)
{
    memset(t, 0, sizeof *t);
    struct phong_scene *s = &t->s;
    s->radius = 1;
    set3(s->material.ambient, 0.2, 0.2, 0.2);
    set3(s->material.diffuse, 0.8, 0.6, 0.4);
    set3(s->material.specular, 0.5, 0.5, 0.5);
    s->material.shininess = 30;
    s->camera.projection = PHONG_PERSPECTIVE;
    set3(s->camera.eye, 0.3, 0.2, 4);
    set3(s->camera.up, 0, 1, 0);
    s->camera.fov = 40;
    s->specular_model = PHONG_MODEL_PHONG;
    s->local_viewer = true;
    s->image = (struct phong_image){w, h, {0.1, 0.1, 0.2}, k, bits, PHONG_ENCODING_SRGB, alpha, {0, 0, w, h}};
    t->l[0].type = PHONG_LIGHT_AMBIENT;
    set3(t->l[0].color, 0.2, 0.2, 0.2);
    t->l[1].type = PHONG_LIGHT_POINT;
    set3(t->l[1].position, 3, 3, 3);
    set3(t->l[1].attenuation, 1, 0.05, 0);
    set3(t->l[1].diffuse, 1, 1, 1);
    set3(t->l[1].specular, 1, 1, 1);
    t->l[2].type = PHONG_LIGHT_SPOT;
    set3(t->l[2].position, -3, 1, 3);
    set3(t->l[2].direction, 3, -1, -3);
    set3(t->l[2].attenuation, 1, 0, 0);
    t->l[2].cutoff = 25;
    t->l[2].exponent = 4;
    set3(t->l[2].diffuse, 0.6, 0.6, 1);
    set3(t->l[2].specular, 1, 1, 1);
    s->lights = t->l;
    s->nlights = 3;
}

/* The job of the row stage: PNG codes, on width threads of pool. */
static struct pipeline_job rows_job(const struct phong_scene *s, enum phong_path path, unsigned width,
                                    struct pool *pool)
{
    struct pipeline_job job = pipeline_job_default();
    job.scene = s;
    job.path = path;
    job.threads = width;
    job.pool = pool;
    return job;
}

/* Keeps every worker of a pool busy until released. */
struct hog {
    struct pool *pool;
    atomic_int release, started;
};
static void hog_task(void *arg, unsigned i)
{
    (void)i;
    struct hog *h = arg;
    atomic_fetch_add(&h->started, 1);
    while (!atomic_load(&h->release)) {
    }
}
static void *hog_thread(void *arg)
{
    struct hog *h = arg;
    pool_for(h->pool, 4, 4, hog_task, h); /* the caller and all three workers */
    return NULL;
}

int main(void)
{
    struct pool *pool = pool_create(3);
    check(pool != NULL, "a pool of three workers");
    static const uint32_t sizes[][2] = {{256, 256}, {300, 257}, {512, 384}, {64, 600}};
    unsigned splits = 0, renders = 0;
    for (size_t si = 0; si < sizeof sizes / sizeof sizes[0]; si++) {
        for (int variant = 0; variant < 3; variant++) {
            struct tscene t;
            scene(&t, sizes[si][0], sizes[si][1], variant == 2 ? 2 : 1, variant == 1 ? 16 : 8, variant == 1);
            size_t nb = phong_image_bytes(&t.s);
            uint8_t *ref = mem_alloc(nb), *got = mem_alloc(nb);
            for (int path = 1; path <= 2; path++) {
                phong_render(&t.s, (enum phong_path)path, ref, NULL);
                for (unsigned width = 2; width <= 4; width++) {
                    struct pipeline_job job = rows_job(&t.s, (enum phong_path)path, width, pool);
                    memset(got, 0xA5, nb);
                    struct phong_render_info info;
                    unsigned long before = pool_worker_tasks(pool);
                    enum pipeline_result rc = pipeline_render_rows(&job, 0, t.s.image.region[3], got, 0, &info);
                    checkf(rc == PIPELINE_DONE && memcmp(ref, got, nb) == 0,
                           "%ux%u variant %d %s on a pool, width %u: phong_render's bytes",
                           sizes[si][0], sizes[si][1], variant, phong_path_name((enum phong_path)path), width);
                    splits += pool_worker_tasks(pool) > before;
                    renders++;
                }
            }
            mem_free(ref);
            mem_free(got);
        }
    }
    /* the workers join a split when they wake, so on a loaded machine a
     * caller may finish a render alone before they do: the split is shown
     * by some render's tasks reaching them, not by every one's */
    checkf(splits > 0, "the renders were split: the workers ran tasks of %u of %u", splits, renders);

    /* small renders stay on the caller: the pool is not asked */
    {
        struct tscene t;
        scene(&t, 128, 128, 1, 8, false);
        size_t nb = phong_image_bytes(&t.s);
        uint8_t *a = mem_alloc(nb), *b = mem_alloc(nb);
        struct pipeline_job job = rows_job(&t.s, PHONG_PATH_AUTO, 4, pool);
        unsigned long before = pool_worker_tasks(pool);
        phong_render(&t.s, PHONG_PATH_AUTO, a, NULL);
        pipeline_render_rows(&job, 0, 128, b, 0, NULL);
        check(memcmp(a, b, nb) == 0 && pool_worker_tasks(pool) == before,
              "a 128x128 render stays on the calling thread (no task reaches the workers)");
        scene(&t, 512, 512, 1, 8, false);
        nb = phong_image_bytes(&t.s);
        mem_free(a);
        mem_free(b);
        a = mem_alloc(nb);
        b = mem_alloc(nb);
        phong_render(&t.s, PHONG_PATH_AUTO, a, NULL);
        job = rows_job(&t.s, PHONG_PATH_AUTO, 1, pool);
        before = pool_worker_tasks(pool);
        pipeline_render_rows(&job, 0, 512, b, 0, NULL);
        check(memcmp(a, b, nb) == 0 && pool_worker_tasks(pool) == before,
              "threads 1 with a pool: the render stays on the caller");
        job = rows_job(&t.s, PHONG_PATH_AUTO, 4, NULL);
        pipeline_render_rows(&job, 0, 512, b, 0, NULL);
        check(memcmp(a, b, nb) == 0, "no pool: the render is on the caller, the same bytes");

        /* every worker busy elsewhere: the caller renders it all, and finishes */
        struct hog h = {.pool = pool};
        pthread_t th;
        int hogging = pthread_create(&th, NULL, hog_thread, &h) == 0;
        while (hogging && atomic_load(&h.started) < 4) {
        }
        memset(b, 0, nb);
        job = rows_job(&t.s, PHONG_PATH_AUTO, 4, pool);
        enum pipeline_result rc = pipeline_render_rows(&job, 0, 512, b, 0, NULL);
        atomic_store(&h.release, 1);
        if (hogging) pthread_join(th, NULL);
        check(hogging && rc == PIPELINE_DONE && memcmp(a, b, nb) == 0,
              "with every worker busy, a split render is finished by its caller, the same bytes");
        mem_free(a);
        mem_free(b);
    }
    /* phong_render_rows: the region cut into row ranges of uneven sizes,
     * each written at a stride with a gap (which must stay untouched), on
     * the caller or a lent pool, gives phong_render's rows on both paths;
     * with a region inside the image too. */
    {
        static const uint32_t cuts[] = {1, 7, 64, 3, 200, 1000};
        for (int variant = 0; variant < 4; variant++) {
            struct tscene t;
            scene(&t, 301, 263, variant == 2 ? 3 : 1, variant == 1 ? 16 : 8, variant == 1);
            if (variant == 3) {
                t.s.image.region[0] = 40;
                t.s.image.region[1] = 31;
                t.s.image.region[2] = 200;
                t.s.image.region[3] = 150;
            }
            size_t nb = phong_image_bytes(&t.s);
            uint32_t rh = t.s.image.region[3];
            size_t rb = nb / rh, stride = rb + (variant == 1 ? 14 : 13); /* uint16_t rows: even */
            uint8_t *ref = mem_alloc(nb), *got = mem_alloc(stride * rh);
            for (int path = 1; path <= 2; path++) {
                phong_render(&t.s, (enum phong_path)path, ref, NULL);
                for (int lent = 0; lent < 2; lent++) {
                    memset(got, 0x5A, stride * rh);
                    struct pipeline_job job = rows_job(&t.s, (enum phong_path)path, 3, pool);
                    uint64_t shaded = 0;
                    int rc = 0;
                    size_t ci = 0;
                    for (uint32_t y = 0; y < rh && rc == 0; ci++) {
                        uint32_t n = cuts[ci % (sizeof cuts / sizeof cuts[0])];
                        if (n > rh - y) n = rh - y;
                        struct phong_render_info info = {PHONG_PATH_AUTO, 0};
                        if (lent) {
                            rc = pipeline_render_rows(&job, y, n, got + stride * y, stride, &info) !=
                                 PIPELINE_DONE;
                        } else {
                            struct phong_rows rows = {PHONG_OUTPUT_CODES, (enum phong_path)path, y, n,
                                                      stride, NULL};
                            rc = phong_render_rows(&t.s, &rows, got + stride * y, &info);
                        }
                        shaded += info.pixels_shaded;
                        y += n;
                    }
                    size_t bad = 0, gap = 0;
                    for (uint32_t y = 0; y < rh; y++) {
                        if (memcmp(got + stride * y, ref + rb * y, rb)) bad++;
                        for (size_t i = rb; i < stride; i++) gap += got[stride * y + i] != 0x5A;
                    }
                    checkf(rc == 0 && bad == 0 && gap == 0 && shaded > 0,
                           "variant %d %s%s: rows rendered in ranges are phong_render's (%zu rows "
                           "differ, %zu gap bytes written)",
                           variant, phong_path_name((enum phong_path)path), lent ? " on a pool" : "", bad, gap);
                }
            }
#define ROWS(y, n, st) (&(struct phong_rows){PHONG_OUTPUT_CODES, PHONG_PATH_AUTO, (y), (n), (st), NULL})
            check(phong_render_rows(&t.s, ROWS(rh - 2, 3, stride), got, NULL) == PHONG_BAD_ROWS &&
                      phong_render_rows(&t.s, ROWS(rh + 1, 0, stride), got, NULL) == PHONG_BAD_ROWS &&
                      phong_render_rows(&t.s, ROWS(0, 1, rb - 1), got, NULL) == PHONG_BAD_ROWS,
                  "rows past the region and a stride shorter than a row are refused");
            struct pipeline_job job = rows_job(&t.s, PHONG_PATH_AUTO, 3, pool);
            check(pipeline_render_rows(&job, rh - 2, 3, got, stride, NULL) == PIPELINE_BAD_JOB &&
                      pipeline_render_rows(&job, 0, 1, got, rb - 1, NULL) == PIPELINE_BAD_JOB,
                  "and by the pipeline's row stage too");
            if (variant == 1)
                check(phong_render_rows(&t.s, ROWS(0, 2, rb + 1), got, NULL) == PHONG_BAD_ROWS &&
                          phong_render_rows(&t.s, ROWS(0, 1, rb), got + 1, NULL) == PHONG_BAD_ROWS,
                      "16 bit: an odd stride or an odd address is refused (uint16_t samples)");
            check(phong_render_rows(&t.s, ROWS(rh, 0, stride), got, NULL) == PHONG_OK,
                  "no rows at the region's end is nothing to do");
#undef ROWS
            mem_free(ref);
            mem_free(got);
        }
    }
    pool_destroy(pool);
    return test_report("test_render_exec");
}
