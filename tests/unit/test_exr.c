/* test_exr.c -- image.format "exr" (contract 1.1): the core's linear pixels
 * (phong_render_rows' PHONG_OUTPUT_LINEAR: the DOUBLE path's batched kernel,
 * or its scalar loop) against the MPFR reference rounded to half and float,
 * the pipeline's split over a pool, and src/output/exr.c's files read back
 * with OpenEXRCore's own decoder.
 *
 * The bound: every channel within 1 ulp of the reference rounded to the
 * channel's type (round to nearest even), >= 99.9 % equal, pixels whose ray
 * passes within 1e-6 r of the silhouette excepted.
 *
 * PHONG_SEED=n reproduces a run of the randomized cases (the seed is printed).
 */
#include <math.h>
#include <openexr.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../testhelp.h"
#include "../tools/exrread.h"
#include "../ref/ref_mpfr.h"
#include "core/phong_dispatch.h" /* the scalar loop's linear rows against the batch's */
#include "core/phong_kernels.h"  /* the one trace, clamped and not */
#include "output/exr.h"
#include "output/pipeline.h"
#include "util/pool.h"
#include "phong.h"
#include "util/alloc.h"

/* The core's linear rows [row0, row0 + nrows) of the region, packed. */
static int render_linear(const struct phong_scene *s, uint32_t row0, uint32_t nrows, double *out)
{
    struct phong_rows rows = {PHONG_OUTPUT_LINEAR, PHONG_PATH_AUTO, row0, nrows, 0, NULL};
    return phong_render_rows(s, &rows, out, NULL);
}

/* ---------- scenes ---------- */

struct tscene {
    struct phong_scene s;
    struct phong_light l[6];
};

static void set3(double *d, double a, double b, double c)
{
    d[0] = a;
    d[1] = b;
    d[2] = c;
}

static struct phong_light *add_light(struct tscene *t, enum phong_light_type type)
{
    struct phong_light *l = &t->l[t->s.nlights++];
    memset(l, 0, sizeof *l);
    l->type = type;
    set3(l->diffuse, 1, 1, 1);
    set3(l->specular, 1, 1, 1);
    set3(l->attenuation, 1, 0, 0);
    l->cutoff = 180;
    return l;
}

/* the contract's defaults with four lights of every kind, a w x h image */
static void lit_scene(struct tscene *t, uint32_t w, uint32_t h)
{
    memset(t, 0, sizeof *t);
    struct phong_scene *s = &t->s;
    s->radius = 1;
    set3(s->material.ambient, 0.2, 0.2, 0.2);
    set3(s->material.diffuse, 0.8, 0.8, 0.8);
    set3(s->material.specular, 0.7, 0.6, 0.5);
    s->material.shininess = 20;
    s->camera.projection = PHONG_PERSPECTIVE;
    set3(s->camera.eye, 0, 0, 4);
    set3(s->camera.up, 0, 1, 0);
    s->camera.fov = 45;
    s->camera.view_height = 2.5;
    s->specular_model = PHONG_MODEL_PHONG;
    s->local_viewer = true;
    s->image.width = w;
    s->image.height = h;
    s->image.samples = 1;
    s->image.bit_depth = 16;
    s->image.region[2] = w;
    s->image.region[3] = h;
    s->lights = t->l;
    struct phong_light *a = add_light(t, PHONG_LIGHT_AMBIENT);
    set3(a->color, 0.2, 0.1, 0.3);
    struct phong_light *l = add_light(t, PHONG_LIGHT_DIRECTIONAL);
    set3(l->direction, -1, -1, -1);
    l = add_light(t, PHONG_LIGHT_POINT);
    set3(l->position, 5, 5, 5);
    set3(l->attenuation, 1, 0.1, 0.01);
    set3(l->diffuse, 0.5, 0.9, 0.3);
    l = add_light(t, PHONG_LIGHT_SPOT);
    set3(l->position, 0, 5, 5);
    set3(l->direction, 0, -1, -1);
    l->cutoff = 30;
    l->exponent = 2;
    set3(l->ambient, 0.05, 0.05, 0.05);
}

static double urand(void)
{
    return (rand() + 0.5) / ((double)RAND_MAX + 1);
}

static double lu(double lo, double hi) /* log-uniform in [10^lo, 10^hi] */
{
    return pow(10, lo + (hi - lo) * urand());
}

static void rand_dir(double d[3])
{
    double z = 2 * urand() - 1, ph = 2 * M_PI * urand(), q = sqrt(fmax(0, 1 - z * z));
    set3(d, q * cos(ph), q * sin(ph), z);
}

/* a random valid scene with colours and intensities well above 1 (HDR) */
static void random_scene(struct tscene *t)
{
    lit_scene(t, 6 + rand() % 20, 6 + rand() % 20);
    struct phong_scene *s = &t->s;
    double r = lu(-3, 3), cd[3], ed[3];
    s->radius = r;
    rand_dir(cd);
    for (int c = 0; c < 3; c++) s->center[c] = r * lu(-1, 2) * cd[c];
    rand_dir(ed);
    double dist = r * lu(0.1, 2);
    for (int c = 0; c < 3; c++) {
        s->camera.eye[c] = s->center[c] + dist * ed[c];
        s->camera.look_at[c] = s->center[c] + r * 0.3 * (urand() - 0.5);
    }
    rand_dir(s->camera.up);
    s->camera.projection = urand() < 0.3 ? PHONG_ORTHOGRAPHIC : PHONG_PERSPECTIVE;
    s->camera.fov = fmin(170, 2 * asin(fmin(1, r / dist)) * 180 / M_PI * 1.5 + 10);
    s->camera.view_height = r * 3;
    s->specular_model = urand() < 0.5 ? PHONG_MODEL_BLINN_PHONG : PHONG_MODEL_PHONG;
    s->material.shininess = urand() < 0.2 ? 0 : lu(-1, 4);
    for (int c = 0; c < 3; c++) {
        s->material.emission[c] = urand() < 0.7 ? 0 : lu(-3, 1);
        s->material.ambient[c] = urand() * 2;
        s->material.diffuse[c] = lu(-2, 1.5);
        s->material.specular[c] = urand() < 0.3 ? 0 : lu(-2, 1.5);
        s->image.background[c] = urand() < 0.3 ? 0 : lu(-3, 2);
    }
    for (size_t i = 1; i < s->nlights; i++) {
        struct phong_light *l = &t->l[i];
        double ld[3];
        rand_dir(ld);
        for (int c = 0; c < 3; c++) {
            l->position[c] = s->center[c] + r * lu(0.05, 1.5) * ld[c];
            l->direction[c] = s->center[c] - l->position[c] + r * (urand() - 0.5);
            l->diffuse[c] = lu(-1, 1);
            l->specular[c] = lu(-1, 1);
        }
        l->attenuation[1] = urand() < 0.5 ? 0 : lu(-2, 0) / r;
    }
    s->image.samples = 1 + rand() % 3;
    s->image.alpha = urand() < 0.4;
    s->image.bit_depth = urand() < 0.5 ? 16 : 32;
}

/* ---------- the half conversion ---------- */

static double half_value(uint16_t h)
{
    int e = h >> 10 & 0x1f, m = h & 0x3ff;
    double v = e == 0 ? ldexp(m, -24) : e == 31 ? (m ? (double)NAN : HUGE_VAL) : ldexp(1024 + m, e - 25);
    return h & 0x8000 ? -v : v;
}

static void test_half(void)
{
    unsigned long bad = 0, n = 0;
    for (uint32_t h = 0; h < 0x7c00; h++) {
        double v = half_value((uint16_t)h);
        double next = half_value((uint16_t)(h + 1));
        double mid = (v + next) / 2; /* exact in double */
        double probes[5] = {v, mid, nextafter(mid, 0), nextafter(mid, INFINITY), nextafter(v, INFINITY)};
        for (int k = 0; k < 5; k++) {
            n++;
            uint16_t a = exrout_half(probes[k]), b = ref_half(probes[k]);
            if (a != b && bad++ < 5)
                printf("# half(%.17g): 0x%04x, MPFR 0x%04x\n", probes[k], a, b);
        }
        /* ties to even: the midpoint goes to the even neighbour */
        if (exrout_half(mid) != ((h & 1) ? h + 1 : h)) bad++;
    }
    checkf(bad == 0, "exrout_half: every half, every midpoint (ties to even) and its neighbours equal MPFR's "
                     "rounding (%lu values, %lu differ)", n, bad);
    check(exrout_half(65504) == 0x7bff && exrout_half(65519.99) == 0x7bff && exrout_half(65520) == 0x7c00 &&
              exrout_half(1e300) == 0x7c00 && exrout_half(INFINITY) == 0x7c00,
          "exrout_half: 65504 is the largest half, 65520 and above infinity");
    check(exrout_half(0x1p-25) == 0 && exrout_half(nextafter(0x1p-25, 1)) == 1 && exrout_half(0x1p-24) == 1 &&
              exrout_half(0) == 0 && exrout_half(-0.0) == 0x8000 && exrout_half(NAN) == 0x7e00,
          "exrout_half: 2^-25 ties to 0, just above it is the least subnormal; -0 and NaN");
    check(exrout_half(1) == 0x3c00 && exrout_half(0.1) == 0x2e66 && exrout_half(-2) == 0xc000,
          "exrout_half: 1, 0.1 and -2 as IEEE binary16");
}

/* ---------- the linear pixels against the reference ---------- */

struct stat {
    unsigned long values, exact, excepted;
    unsigned maxulp;
};
static struct stat st_half, st_float;

/* ulps between two non-negative values of the channel type (their bit
 * patterns are ordered like the values) */
static unsigned ulps(const void *a, const void *b, size_t idx, unsigned bits)
{
    uint32_t x, y;
    if (bits == 16) {
        x = ((const uint16_t *)a)[idx];
        y = ((const uint16_t *)b)[idx];
    } else {
        memcpy(&x, (const float *)a + idx, 4);
        memcpy(&y, (const float *)b + idx, 4);
    }
    return x > y ? x - y : y - x;
}

/* Renders s (term 0 = I) linear, packs it to s->image.bit_depth and holds
 * it to the reference; returns 1 if the bound holds */
static int check_linear(const struct phong_scene *s, int term, const char *what)
{
    const struct phong_image *im = &s->image;
    unsigned bits = im->bit_depth, ch = im->alpha ? 4 : 3;
    size_t n = (size_t)im->region[2] * im->region[3] * ch;
    double *lin = mem_alloc(n * sizeof *lin);
    void *got = mem_alloc(n * 4), *want = mem_alloc(n * 4);
    int rc = render_linear(s, 0, im->region[3], lin);
    exrout_pack(lin, n, bits, got);
    ref_render_linear(s, term, bits, want);
    unsigned long values = 0, exact = 0, exc = 0;
    unsigned maxd = 0;
    int finite = 1;
    for (size_t v = 0; v < n; v++) finite &= !isnan(lin[v]) && lin[v] >= 0;
    for (uint32_t jj = 0; jj < im->region[3]; jj++)
        for (uint32_t ii = 0; ii < im->region[2]; ii++) {
            size_t base = ((size_t)jj * im->region[2] + ii) * ch;
            unsigned d = 0;
            for (unsigned c = 0; c < ch; c++) {
                unsigned u = ulps(got, want, base + c, bits);
                if (u > d) d = u;
            }
            if (d > 1 && ref_pixel_near_silhouette(s, im->region[0] + ii, im->region[1] + jj)) {
                exc++;
                continue;
            }
            if (d > 1 && getenv("PHONG_TRACE_MAX"))
                printf("# %s: pixel (%u, %u) off by %u ulp\n", what, im->region[0] + ii, im->region[1] + jj, d);
            for (unsigned c = 0; c < ch; c++) {
                unsigned u = ulps(got, want, base + c, bits);
                values++;
                exact += u == 0;
                if (u > maxd) maxd = u;
            }
        }
    struct stat *st = bits == 16 ? &st_half : &st_float;
    st->values += values;
    st->exact += exact;
    st->excepted += exc;
    if (maxd > st->maxulp) st->maxulp = maxd;
    int ok = rc == 0 && finite && maxd <= 1 &&
             (double)exact >= 0.999 * (double)values - (values < 1000 ? 1 : 0);
    checkf(ok, "%s (%s): within 1 ulp of the reference (max %u) and %.3f %% equal (%lu values, %lu excepted)", what,
           bits == 16 ? "half" : "float", maxd, values ? 100.0 * exact / values : 100.0, values, exc);
    mem_free(lin);
    mem_free(got);
    mem_free(want);
    return ok;
}

static void both_depths(struct phong_scene *s, const char *what)
{
    unsigned keep = s->image.bit_depth;
    s->image.bit_depth = 16;
    check_linear(s, 0, what);
    s->image.bit_depth = 32;
    check_linear(s, 0, what);
    s->image.bit_depth = keep;
}

static void test_linear(unsigned seed)
{
    struct tscene t;
    char name[160];
    lit_scene(&t, 40, 32);
    both_depths(&t.s, "lit scene");
    lit_scene(&t, 24, 20);
    t.s.image.samples = 3;
    t.s.image.alpha = true;
    set3(t.s.image.background, 0.3, 7, 1e3);
    both_depths(&t.s, "3x3 samples, alpha (premultiplied), background 0.3, 7, 1e3");
    lit_scene(&t, 24, 20);
    t.s.image.samples = 2;
    set3(t.s.image.background, 0.1, 70000, 1e-7);
    set3(t.s.material.emission, 3, 0, 1e5);
    set3(t.s.material.specular, 50, 50, 50);
    t.s.material.shininess = 1e6;
    both_depths(&t.s, "HDR: emission 1e5 (half: inf), background 70000, specular 50, shininess 1e6");
    lit_scene(&t, 16, 16);
    t.s.camera.projection = PHONG_ORTHOGRAPHIC;
    t.s.specular_model = PHONG_MODEL_BLINN_PHONG;
    set3(t.s.material.ambient, 0, 0, 0);
    t.s.lights = t.l + 1; /* no ambient light: values down to 0 at the terminator */
    t.s.nlights = 3;
    both_depths(&t.s, "orthographic, Blinn-Phong, no ambient");
    lit_scene(&t, 16, 16);
    set3(t.s.camera.eye, 0, 0, 0.5); /* inside the sphere */
    t.s.camera.fov = 120;
    both_depths(&t.s, "the eye inside the sphere");
    /* the contract's hard cases that reach the linear values */
    lit_scene(&t, 16, 16);
    t.s.radius = 1;
    set3(t.s.camera.eye, 0, 0, 1e8); /* radius 1 at distance 1e8 */
    t.s.camera.fov = 2.5e-6;
    both_depths(&t.s, "radius 1 at distance 1e8");
    lit_scene(&t, 16, 16);
    t.s.radius = 1e30;
    set3(t.s.camera.eye, 0, 0, 4e30);
    set3(t.l[2].position, 5e30, 5e30, 5e30);
    set3(t.l[2].attenuation, 1, 1e-31, 1e-62);
    set3(t.l[3].position, 0, 5e30, 5e30);
    both_depths(&t.s, "radius 1e30, the scene scaled to match");
    lit_scene(&t, 16, 16);
    t.s.material.shininess = 1e9;
    t.l[3].exponent = 1e6;
    t.l[3].cutoff = 90;
    both_depths(&t.s, "shininess 1e9, spot exponent 1e6, cutoff 90");
    lit_scene(&t, 16, 16);
    t.l[3].cutoff = 0;
    t.s.material.shininess = 1e-6;
    set3(t.l[1].direction, 0, 0, 1); /* a light exactly behind: no specular leak */
    both_depths(&t.s, "cutoff 0, shininess 1e-6, a light from behind");
    lit_scene(&t, 16, 16);
    set3(t.l[2].position, 0, 0, 1); /* a light on the surface */
    set3(t.s.material.diffuse, 1e10, 1e-10, 0);
    both_depths(&t.s, "a light on the surface, diffuse 1e10 and 1e-10");
    /* a term alone, linear: the reference computes it from its own sum */
    for (int term = 1; term <= 4; term++) {
        lit_scene(&t, 20, 16);
        set3(t.s.material.emission, 0.5, 2, 0);
        struct tscene z = t;
        z.s.lights = z.l;
        double *k[4] = {z.s.material.emission, z.s.material.ambient, z.s.material.diffuse,
                        z.s.material.specular};
        for (int o = 0; o < 4; o++)
            if (o != term - 1) set3(k[o], 0, 0, 0);
        snprintf(name, sizeof name, "term %d alone (the scene layer's zeroing)", term);
        /* the reference shades t's own material, showing the term */
        struct phong_scene rs = z.s;
        rs.material = t.s.material;
        size_t n = (size_t)20 * 16 * 3;
        double *lin = mem_alloc(n * sizeof *lin);
        uint16_t *got = mem_alloc(n * 2), *want = mem_alloc(n * 2);
        render_linear(&z.s, 0, 16, lin);
        exrout_pack(lin, n, 16, got);
        ref_render_linear(&rs, term, 16, want);
        unsigned maxd = 0;
        for (size_t v = 0; v < n; v++) {
            unsigned u = ulps(got, want, v, 16);
            if (u > maxd && !ref_pixel_near_silhouette(&rs, (uint32_t)(v / 3 % 20), (uint32_t)(v / 3 / 20))) maxd = u;
        }
        checkf(maxd <= 1, "%s: within 1 ulp (half) of the reference's term (max %u)", name, maxd);
        mem_free(lin);
        mem_free(got);
        mem_free(want);
    }
    srand(seed);
    for (int k = 0; k < 200; k++) {
        random_scene(&t);
        snprintf(name, sizeof name, "random HDR scene %d (seed %u)", k, seed);
        check_linear(&t.s, 0, name);
    }
}

/* One trace: the linear sample is the DOUBLE path's sample before its
 * clamp (clamp(phong__trace_double unclamped) == phong__trace_double
 * clamped, bit for bit, on every sample of random scenes), and the batched
 * kernel's linear rows are the scalar loop's, bit for bit (the scalar loop
 * is the definition; the batch is what renders them). */
static void test_one_trace(unsigned seed)
{
    srand(seed + 1);
    unsigned long samples = 0, bad = 0, rows_bad = 0, scenes = 0;
    for (int k = 0; k < 80; k++) {
        struct tscene t;
        random_scene(&t);
        struct phong__ctx x;
        phong__ctx_init(&t.s, &x);
        const struct phong_image *im = &t.s.image;
        for (uint32_t j = 0; j < im->height; j++)
            for (uint32_t q = 0; q < im->samples; q++)
                for (uint32_t i = 0; i < im->width; i++)
                    for (uint32_t p = 0; p < im->samples; p++) {
                        double a[3], b[3];
                        double X = phong__X(&x, i, p), Y = phong__Y(&x, j, q);
                        int ha = phong__trace_double(&x, X, Y, a, PHONG__UNCLAMPED);
                        int hb = phong__trace_double(&x, X, Y, b, PHONG__CLAMPED);
                        samples++;
                        int same = ha == hb;
                        for (int c = 0; c < 3 && same && ha; c++) same = fmin(1, fmax(0, a[c])) == b[c];
                        bad += !same;
                    }
        size_t n = (size_t)im->region[2] * im->region[3] * (im->alpha ? 4 : 3);
        double *batch = mem_alloc(n * sizeof *batch), *scalar = mem_alloc(n * sizeof *scalar);
        struct phong_rows rows = {PHONG_OUTPUT_LINEAR, PHONG_PATH_AUTO, 0, im->region[3], 0, NULL};
        phong_render_rows(&t.s, &rows, batch, NULL);
        phong__render_rows_with(&t.s, &rows, scalar, NULL,
                                &(struct phong__render_opts){.scalar_double = true});
        rows_bad += memcmp(batch, scalar, n * sizeof *batch) != 0;
        scenes += phong__dbatch_ok(&x);
        mem_free(batch);
        mem_free(scalar);
    }
    checkf(bad == 0, "the linear sample is the clamped one before its clamp, bit for bit (%lu samples, %lu differ)",
           samples, bad);
    checkf(rows_bad == 0 && scenes > 40,
           "linear rows by the batched kernel are the scalar loop's, bit for bit (%lu of 80 scenes differ; "
           "%lu batched)", rows_bad, scenes);
}

/* regions, bands and threads change no value */
static void test_stitch(void)
{
    struct tscene t;
    lit_scene(&t, 67, 53);
    t.s.image.samples = 2;
    t.s.image.alpha = true;
    size_t full_n = (size_t)67 * 53 * 4;
    double *full = mem_alloc(full_n * sizeof *full), *part = mem_alloc(full_n * sizeof *part);
    render_linear(&t.s, 0, 53, full);
    /* the pipeline's split over a pool of 3 workers, and over none */
    struct pool *pool = pool_create(3);
    t.s.image.samples = 8; /* enough work for the split to happen */
    double *big = mem_alloc(full_n * sizeof *big);
    render_linear(&t.s, 0, 53, big);
    struct pipeline_job job = pipeline_job_default();
    job.format = PIPELINE_EXR;
    job.scene = &t.s;
    job.threads = 4;
    job.pool = pool;
    /* (whether the workers took tasks depends on how soon they wake: the
     * values must not, which is what is checked; test_render_exec counts
     * the splits) */
    enum pipeline_result pr = pipeline_render_rows(&job, 0, 53, part, 0, NULL);
    check(pr == PIPELINE_DONE && memcmp(big, part, full_n * sizeof *big) == 0,
          "split over a pool's 4 threads: the one call's values");
    job.pool = NULL;
    memset(part, 0, full_n * sizeof *part);
    pr = pipeline_render_rows(&job, 0, 53, part, 0, NULL);
    check(pr == PIPELINE_DONE && memcmp(big, part, full_n * sizeof *big) == 0,
          "with no pool, on the calling thread: the same values");
    mem_free(big);
    pool_destroy(pool);
    t.s.image.samples = 2;
    for (uint32_t y = 0; y < 53; y += 10) render_linear(&t.s, y, 53 - y < 10 ? 53 - y : 10, part + (size_t)y * 67 * 4);
    check(memcmp(full, part, full_n * sizeof *full) == 0, "bands of 10 rows give the whole call's values");
    static const uint32_t regs[4][4] = {{0, 0, 1, 1}, {13, 7, 30, 20}, {66, 52, 1, 1}, {5, 40, 62, 13}};
    for (int k = 0; k < 4; k++) {
        struct phong_scene r = t.s;
        memcpy(r.image.region, regs[k], sizeof regs[k]);
        render_linear(&r, 0, regs[k][3], part);
        int same = 1;
        for (uint32_t j = 0; j < regs[k][3]; j++)
            same &= memcmp(part + (size_t)j * regs[k][2] * 4,
                           full + (((size_t)(regs[k][1] + j) * 67) + regs[k][0]) * 4, regs[k][2] * 4 * sizeof *full) == 0;
        checkf(same, "region [%u, %u, %u, %u]: its pixels are the full image's, bit for bit", regs[k][0], regs[k][1],
               regs[k][2], regs[k][3]);
    }
    mem_free(full);
    mem_free(part);
}

/* ---------- the file, read back with OpenEXRCore ---------- */

static void test_file(void)
{
    struct tscene t;
    for (int v = 0; v < 4; v++) {
        lit_scene(&t, 37, 29); /* not a multiple of ZIP's 16 lines */
        t.s.image.alpha = v & 1;
        t.s.image.bit_depth = v & 2 ? 32 : 16;
        set3(t.s.image.background, 0.25, 1e4, 3);
        if (v == 3) {
            uint32_t reg[4] = {5, 9, 20, 17};
            memcpy(t.s.image.region, reg, sizeof reg);
        }
        const struct phong_image *im = &t.s.image;
        unsigned ch = im->alpha ? 4 : 3, bits = im->bit_depth;
        size_t n = (size_t)im->region[2] * im->region[3] * ch;
        double *lin = mem_alloc(n * sizeof *lin);
        void *px = mem_alloc(n * bits / 8);
        render_linear(&t.s, 0, im->region[3], lin);
        exrout_pack(lin, n, bits, px);
        struct exrout_image ei = {im->region[2], im->region[3], im->region[0], im->region[1],
                                  im->width, im->height, bits, im->alpha, 1, NULL};
        struct pool *pool3 = pool_create(2);
        char *file = NULL, *again = NULL;
        size_t len = 0, len2 = 0;
        int rc = exrout_encode(&ei, px, &file, &len);
        ei.threads = 3; /* chunks compressed by three threads: the same bytes */
        ei.pool = pool3;
        exrout_encode(&ei, px, &again, &len2);
        ei.threads = 0;
        ei.pool = NULL;
        pool_destroy(pool3);
        char what[96];
        snprintf(what, sizeof what, "%u-bit %s%s", bits, im->alpha ? "RGBA" : "RGB", v == 3 ? ", region" : "");
        checkf(rc == 0 && len > 8 && !memcmp(file, "\x76\x2f\x31\x01", 4), "%s: an OpenEXR file (magic 76 2f 31 01)",
               what);
        checkf(len == len2 && !memcmp(file, again, len),
               "%s: the same pixels give the same bytes, with 1 and with 3 threads", what);
        struct exrread d;
        int dr = rc == 0 ? exrread(file, len, &d) : -1;
        checkf(dr == 0, "%s: OpenEXRCore reads it back", what);
        if (dr == 0) {
            int want_type = bits == 16 ? EXR_PIXEL_HALF : EXR_PIXEL_FLOAT;
            int chan_ok = d.nch == (int)ch;
            /* the channel list is sorted: A, B, G, R */
            const char *order = ch == 4 ? "ABGR" : "BGR";
            for (int k = 0; k < d.nch && chan_ok; k++) chan_ok = d.names[k] == order[k] && d.types[k] == want_type;
            chan_ok = chan_ok && d.bits == bits;
            checkf(chan_ok, "%s: channels %s, all %s", what, order, bits == 16 ? "HALF" : "FLOAT");
            checkf(d.compression == EXR_COMPRESSION_ZIP, "%s: ZIP compression", what);
            checkf(d.x0 == (int)im->region[0] && d.y0 == (int)im->region[1] &&
                       d.x1 == (int)(im->region[0] + im->region[2] - 1) &&
                       d.y1 == (int)(im->region[1] + im->region[3] - 1) && d.dx1 == (int)im->width - 1 &&
                       d.dy1 == (int)im->height - 1,
                   "%s: data window the region, display window the image", what);
            checkf(!memcmp(d.px, px, n * bits / 8), "%s: every channel value reads back bit for bit", what);
            free(d.px);
        }
        if (v == 0) {
            FILE *f = fopen(getenv("EXR_SAMPLE") ? getenv("EXR_SAMPLE") : "/dev/null", "wb");
            if (f) {
                fwrite(file, 1, len, f);
                fclose(f);
            }
        }
        mem_free(file);
        mem_free(again);
        mem_free(lin);
        mem_free(px);
    }
    /* allocation failure: -1, nothing leaked (the sweep ends when it succeeds) */
    {
        uint16_t one[3] = {0x3c00, 0, 0x7c00};
        struct exrout_image ei = {1, 1, 0, 0, 1, 1, 16, false, 2, NULL};
        int ok = 1, k;
        for (k = 0; k < 200; k++) {
            char *f = NULL;
            size_t l = 0;
            mem_fail_after(k);
            int rc = exrout_encode(&ei, one, &f, &l);
            mem_fail_after(-1);
            if (rc == 0) {
                mem_free(f);
                break;
            }
            ok &= f == NULL && l == 0;
        }
        checkf(ok && k < 200, "exrout_encode: each of the first %d allocations failing gives -1 and no file", k);
        struct exrout_image bad = ei;
        bad.bits = 8;
        char *f = NULL;
        size_t l = 0;
        check(exrout_encode(&bad, one, &f, &l) == EXROUT_NO_MEMORY && f == NULL, "exrout_encode: bits 8 is refused");
    }
}

int main(void)
{
    unsigned seed = (unsigned)time(NULL);
    const char *e = getenv("PHONG_SEED");
    if (e) seed = (unsigned)strtoul(e, NULL, 10);
    printf("# seed %u (PHONG_SEED=%u reproduces this run)\n", seed, seed);
    check(exrout_available(), "OpenEXRCore loads on first use (dlopen of the build's soname)");
    test_half();
    test_one_trace(seed);
    test_stitch();
    test_linear(seed);
    test_file();
    printf("# exr half: max %u ulp, %.4f %% equal over %lu channel values (%lu pixels excepted)\n", st_half.maxulp,
           st_half.values ? 100.0 * st_half.exact / st_half.values : 100.0, st_half.values, st_half.excepted);
    printf("# exr float: max %u ulp, %.4f %% equal over %lu channel values (%lu pixels excepted)\n", st_float.maxulp,
           st_float.values ? 100.0 * st_float.exact / st_float.values : 100.0, st_float.values, st_float.excepted);
    return test_report("test_exr");
}
