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
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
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

    /* exrout_pack (four at a time where the CPU converts, the rest one by
     * one) gives exrout_half's patterns: every probe above, at each of the
     * four positions of a group, the specials, and random doubles of every
     * binade a half reaches and beyond, either sign */
    size_t cap = 5u * 0x7c00 + 64 + 400000;
    double *in = mem_alloc(cap * sizeof *in);
    uint16_t *out = mem_alloc(cap * sizeof *out);
    size_t m = 0;
    for (uint32_t h = 0; h < 0x7c00; h++) {
        double v = half_value((uint16_t)h), next = half_value((uint16_t)(h + 1)), mid = (v + next) / 2;
        in[m++] = v, in[m++] = mid, in[m++] = nextafter(mid, 0), in[m++] = nextafter(mid, INFINITY);
        in[m++] = nextafter(v, INFINITY);
    }
    const double specials[] = {0, -0.0, 65504, 65519.99, 65520, nextafter(65520, 0), 1e300, INFINITY,
                                      -INFINITY, NAN, -NAN, 0x1p-25, nextafter(0x1p-25, 1), 0x1p-24, 0x1p-14,
                                      nextafter(0x1p-14, 0), 0x1p-126, 0x1p-149, 0x1p-150, 1e-300, 4.9e-324,
                                      3.4028235677973366e38, 3.5e38, -2, -1e-6, 0.1, 1};
    for (size_t k = 0; k < sizeof specials / sizeof *specials; k++) in[m++] = specials[k];
    for (int k = 0; k < 400000; k++) {
        /* a random fraction, an exponent of 2^-40 .. 2^20 */
        uint64_t u = ((uint64_t)rand() << 31 ^ (uint64_t)rand()) & ((UINT64_C(1) << 52) - 1);
        u |= (uint64_t)(1023 - 40 + rand() % 61) << 52 | (uint64_t)(rand() & 1) << 63;
        memcpy(&in[m++], &u, sizeof u);
    }
    unsigned long diff = 0;
    for (size_t off = 0; off < 4; off++) {
        exrout_pack(in + off, m - off, 16, out);
        for (size_t k = 0; k < m - off; k++)
            if (out[k] != exrout_half(in[off + k]) && diff++ < 5)
                printf("# pack(%.17g): 0x%04x, half 0x%04x\n", in[off + k], out[k], exrout_half(in[off + k]));
    }
    checkf(diff == 0, "exrout_pack: %zu values at four alignments (every probe, the specials, random doubles "
                      "of 61 binades, either sign) equal exrout_half's patterns (%lu differ)", m, diff);
    mem_free(in);
    mem_free(out);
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

/* ---------- the chunks' deflate against OpenEXRCore's own ZIP ---------- */

/* A file in memory, written by pwrite-like calls. */
struct msink {
    char *p;
    size_t n, cap;
};

static int64_t msink_write(exr_const_context_t ctxt, void *ud, const void *buf, uint64_t sz, uint64_t off,
                           exr_stream_error_func_ptr_t err)
{
    (void)ctxt;
    (void)err;
    struct msink *m = ud;
    size_t end = (size_t)(off + sz);
    if (end > m->cap) {
        size_t cap = m->cap ? m->cap : 4096;
        while (cap < end) cap *= 2;
        char *q = realloc(m->p, cap);
        if (!q) return -1;
        m->p = q;
        m->cap = cap;
    }
    if (off > m->n) memset(m->p + m->n, 0, (size_t)off - m->n);
    memcpy(m->p + off, buf, (size_t)sz);
    if (end > m->n) m->n = end;
    return (int64_t)sz;
}

/* The file OpenEXRCore itself writes for these pixels: its own pack and its
 * own ZIP (zlib's compress2 at level 1, as exr.c had it before ISA-L), the
 * same header as exrout's. 0, or -1 (*out freed). */
static int zlib_file(const struct exrout_image *im, const void *px, char **out, size_t *len)
{
    struct msink m = {NULL, 0, 0};
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.user_data = &m;
    init.write_fn = msink_write;
    init.error_handler_fn = exrread_quiet;
    exr_context_t c = NULL;
    int part = 0;
    exr_result_t r = exr_start_write(&c, "ref.exr", EXR_WRITE_FILE_DIRECTLY, &init);
    if (r == EXR_ERR_SUCCESS) r = exr_add_part(c, NULL, EXR_STORAGE_SCANLINE, &part);
    exr_attr_box2i_t disp, data;
    exr_attr_v2f_t swc;
    memset(&disp, 0, sizeof disp);
    memset(&swc, 0, sizeof swc);
    disp.max.x = (int32_t)im->full_width - 1;
    disp.max.y = (int32_t)im->full_height - 1;
    data.min.x = (int32_t)im->x0;
    data.min.y = (int32_t)im->y0;
    data.max.x = (int32_t)(im->x0 + im->width - 1);
    data.max.y = (int32_t)(im->y0 + im->height - 1);
    if (r == EXR_ERR_SUCCESS)
        r = exr_initialize_required_attr(c, part, &disp, &data, 1.f, &swc, 1.f, EXR_LINEORDER_INCREASING_Y,
                                         EXR_COMPRESSION_ZIP);
    if (r == EXR_ERR_SUCCESS) r = exr_set_zip_compression_level(c, part, 1);
    static const char *const names[4] = {"R", "G", "B", "A"};
    int ch = im->alpha ? 4 : 3, bpe = (int)im->bits / 8;
    exr_pixel_type_t pt = im->bits == 16 ? EXR_PIXEL_HALF : EXR_PIXEL_FLOAT;
    for (int k = 0; k < ch && r == EXR_ERR_SUCCESS; k++)
        r = exr_add_channel(c, part, names[k], pt, EXR_PERCEPTUALLY_LINEAR, 1, 1);
    if (r == EXR_ERR_SUCCESS) r = exr_write_header(c);
    int32_t lines = 1;
    if (r == EXR_ERR_SUCCESS) r = exr_get_scanlines_per_chunk(c, part, &lines);
    exr_encode_pipeline_t enc = EXR_ENCODE_PIPELINE_INITIALIZER;
    int inited = 0;
    size_t row = (size_t)im->width * ch * bpe;
    for (uint32_t y = 0; y < im->height && r == EXR_ERR_SUCCESS; y += (uint32_t)lines) {
        exr_chunk_info_t ci;
        r = exr_write_scanline_chunk_info(c, part, (int)(im->y0 + y), &ci);
        if (r == EXR_ERR_SUCCESS)
            r = inited ? exr_encoding_update(c, part, &ci, &enc) : exr_encoding_initialize(c, part, &ci, &enc);
        if (r != EXR_ERR_SUCCESS) break;
        inited = 1;
        for (int k = 0; k < enc.channel_count; k++) {
            exr_coding_channel_info_t *cc = &enc.channels[k];
            char nm = cc->channel_name[0];
            int idx = nm == 'R' ? 0 : nm == 'G' ? 1 : nm == 'B' ? 2 : 3;
            cc->encode_from_ptr = (const uint8_t *)px + row * y + (size_t)idx * bpe;
            cc->user_pixel_stride = ch * bpe;
            cc->user_line_stride = (int32_t)row;
            cc->user_data_type = (uint16_t)pt;
            cc->user_bytes_per_element = (int16_t)bpe;
        }
        r = exr_encoding_choose_default_routines(c, part, &enc);
        if (r == EXR_ERR_SUCCESS) r = exr_encoding_run(c, part, &enc);
    }
    if (inited) exr_encoding_destroy(c, &enc);
    if (c) {
        exr_result_t f = exr_finish(&c);
        if (r == EXR_ERR_SUCCESS) r = f;
    }
    if (r != EXR_ERR_SUCCESS) {
        free(m.p);
        return -1;
    }
    *out = m.p;
    *len = m.n;
    return 0;
}

/* How many of a file's chunks are stored (packed size = unpacked size:
 * what a reader takes as uncompressed), into *stored, of *total. */
static int stored_chunks(const char *file, size_t len, int *stored, int *total)
{
    struct src sr = {file, len};
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.user_data = &sr;
    init.read_fn = src_read;
    init.size_fn = src_size;
    init.error_handler_fn = exrread_quiet;
    exr_context_t c = NULL;
    *stored = *total = 0;
    if (exr_start_read(&c, "memory.exr", &init) != EXR_ERR_SUCCESS) return -1;
    exr_attr_box2i_t dw;
    int32_t lines = 1;
    exr_result_t r = exr_get_data_window(c, 0, &dw);
    if (r == EXR_ERR_SUCCESS) r = exr_get_scanlines_per_chunk(c, 0, &lines);
    for (int y = dw.min.y; y <= dw.max.y && r == EXR_ERR_SUCCESS; y += lines) {
        exr_chunk_info_t ci;
        r = exr_read_scanline_chunk_info(c, 0, y, &ci);
        if (r != EXR_ERR_SUCCESS) break;
        ++*total;
        *stored += ci.packed_size == ci.unpacked_size;
    }
    exr_finish(&c);
    return r == EXR_ERR_SUCCESS ? 0 : -1;
}

/* One image both ways: exrout's file (ISA-L) and OpenEXRCore's (zlib) decode
 * to the same values, which are the pixels given. Returns whether they do;
 * the files' stored chunks in *stored (exrout's) and *zstored (zlib's). */
static int same_decode(const struct exrout_image *ei, const void *px, size_t bytes, const char *what, int *stored,
                       int *zstored, int *total, int *same_file)
{
    char *mine = NULL, *ref = NULL;
    size_t ml = 0, rl = 0;
    struct exrread a, b;
    memset(&a, 0, sizeof a);
    memset(&b, 0, sizeof b);
    int ok = exrout_encode(ei, px, &mine, &ml) == 0 && zlib_file(ei, px, &ref, &rl) == 0;
    ok = ok && exrread(mine, ml, &a) == 0 && exrread(ref, rl, &b) == 0;
    ok = ok && a.nch == b.nch && a.bits == b.bits && a.compression == EXR_COMPRESSION_ZIP &&
         a.compression == b.compression && a.x0 == b.x0 && a.y0 == b.y0 && a.x1 == b.x1 && a.y1 == b.y1 &&
         a.dx1 == b.dx1 && a.dy1 == b.dy1 && !memcmp(a.names, b.names, sizeof a.names);
    ok = ok && !memcmp(a.px, b.px, bytes) && !memcmp(a.px, px, bytes);
    int zt = 0;
    ok = ok && stored_chunks(mine, ml, stored, total) == 0 && stored_chunks(ref, rl, zstored, &zt) == 0;
    *same_file = ok && ml == rl && !memcmp(mine, ref, ml);
    if (!ok) printf("# %s: exrout's and OpenEXRCore's files decode differently\n", what);
    free(a.px);
    free(b.px);
    mem_free(mine);
    free(ref);
    return ok;
}

static void test_zip_against_zlib(unsigned seed)
{
    srand(seed + 7);
    struct tscene t;
    int ok = 1, scenes = 0, compressed = 0, differ = 0;
    for (int i = 0; i < 60; i++) {
        random_scene(&t);
        struct phong_image *im = &t.s.image;
        im->width = im->region[2] = 16 + (uint32_t)(rand() % 200);
        im->height = im->region[3] = 1 + (uint32_t)(rand() % 70);
        unsigned ch = im->alpha ? 4 : 3, bits = im->bit_depth;
        size_t n = (size_t)im->width * im->height * ch;
        double *lin = mem_alloc(n * sizeof *lin);
        void *px = mem_alloc(n * bits / 8);
        render_linear(&t.s, 0, im->height, lin);
        exrout_pack(lin, n, bits, px);
        struct exrout_image ei = {im->width, im->height, 0, 0, im->width, im->height, bits, im->alpha, 1, NULL};
        char what[64];
        snprintf(what, sizeof what, "random scene %d (%ux%u, %u-bit)", i, im->width, im->height, bits);
        int st = 0, zst = 0, tot = 0, same = 0;
        ok &= same_decode(&ei, px, n * bits / 8, what, &st, &zst, &tot, &same);
        compressed += tot - st;
        differ += !same;
        scenes++;
        mem_free(lin);
        mem_free(px);
    }
    checkf(ok, "%d random scenes: exrout's ZIP (ISA-L) and OpenEXRCore's (zlib) decode to the same values, "
               "the pixels given", scenes);
    checkf(compressed > 0 && differ > 0, "and they are other bytes (%d files differ; %d chunks deflated)", differ,
           compressed);

    /* noise does not shrink: every chunk stored, as OpenEXRCore stores it,
     * so the files are the same bytes; a half-noise image stores only the
     * noise's chunks; a 1-pixel chunk (6 bytes) is stored too */
    for (int v = 0; v < 6; v++) {
        unsigned bits = v & 1 ? 32 : 16;
        bool alpha = v & 2;
        uint32_t w = v < 4 ? 97 : 1 + (uint32_t)v - 4, h = v < 4 ? 40 : 3;
        unsigned ch = alpha ? 4 : 3;
        size_t bytes = (size_t)w * h * ch * bits / 8;
        unsigned char *px = mem_alloc(bytes);
        for (size_t k = 0; k < bytes; k++) px[k] = (unsigned char)(rand() >> 7);
        struct exrout_image ei = {w, h, 0, 0, w, h, bits, alpha, 2, NULL};
        struct pool *pool = pool_create(1);
        ei.pool = pool;
        char what[64];
        snprintf(what, sizeof what, "noise %ux%u %u-bit%s", w, h, bits, alpha ? " RGBA" : "");
        int st = 0, zst = 0, tot = 0, same = 0;
        int dec = same_decode(&ei, px, bytes, what, &st, &zst, &tot, &same);
        checkf(dec && tot > 0 && st == tot && zst == tot && same,
               "%s: decodes to the pixels; all %d chunks stored (%d), as OpenEXRCore stores them (%d): the same file",
               what, tot, st, zst);
        if (v < 4) {
            /* the first 16-row chunk zeros (compressible), the rest noise */
            memset(px, 0, (size_t)w * 16 * ch * bits / 8);
            dec = same_decode(&ei, px, bytes, what, &st, &zst, &tot, &same);
            checkf(dec && tot == 3 && st == 2 && zst == 2,
                   "%s, its first chunk zeros: decodes to the pixels; 2 of %d chunks stored (%d), the zeros deflated",
                   what, tot, st);
        }
        pool_destroy(pool);
        mem_free(px);
    }
}

/* An encode on a thread whose stack is placed by the test: the caller's
 * lane keeps its ISA-L stream on its stack. */
struct deep {
    const struct exrout_image *ei;
    const void *px;
    char *f;
    size_t l;
    int rc;
};

static void *encode_on(void *arg)
{
    struct deep *dp = arg;
    dp->rc = exrout_encode(dp->ei, dp->px, &dp->f, &dp->l);
    return NULL;
}

#define STACK_WINDOW (64u * 1024)
#define STACK_WINDOWS 1024u
#define STACK_SIZE (512u * 1024)

/* exrout_encode with the stack of a thread ending at window k of arena. */
static int encode_at(unsigned char *arena, unsigned k, struct deep *dp)
{
    pthread_attr_t at;
    pthread_t th;
    if (pthread_attr_init(&at)) return -1;
    int r = pthread_attr_setstack(&at, arena + (size_t)k * STACK_WINDOW + (k % 7) * 4096, STACK_SIZE);
    if (!r) r = pthread_create(&th, &at, encode_on, dp);
    pthread_attr_destroy(&at);
    if (!r) r = pthread_join(th, NULL);
    return r ? -1 : dp->rc;
}

/* ISA-L's level 1 body, started without history, hashes the stream's
 * address (pngout.c, PRIME): the same pixels must give the same bytes
 * wherever the stream is. */
static void test_zip_address(void)
{
    struct tscene t;
    int ok = 1, files = 0;
    size_t alen = (size_t)STACK_WINDOWS * STACK_WINDOW + STACK_SIZE + 8 * 4096;
    unsigned char *arena = mmap(NULL, alen, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (arena == MAP_FAILED) arena = NULL;
    check(arena != NULL, "a mapping for the threads' stacks");
    for (int v = 0; v < 4; v++) {
        lit_scene(&t, v < 2 ? 37 : 5, v < 2 ? 29 : 3);
        t.s.image.bit_depth = v & 1 ? 32 : 16;
        const struct phong_image *im = &t.s.image;
        size_t n = (size_t)im->width * im->height * 3;
        double *lin = mem_alloc(n * sizeof *lin);
        void *px = mem_alloc(n * im->bit_depth / 8);
        render_linear(&t.s, 0, im->height, lin);
        exrout_pack(lin, n, im->bit_depth, px);
        struct exrout_image ei = {im->width, im->height, 0, 0, im->width, im->height, im->bit_depth, false, 1, NULL};
        char *first = NULL;
        size_t fl = 0;
        ok &= exrout_encode(&ei, px, &first, &fl) == 0;
        for (unsigned k = 0; k < STACK_WINDOWS && arena; k++) {
            struct deep dp = {&ei, px, NULL, 0, -1};
            int rc = encode_at(arena, k, &dp);
            files++;
            ok &= rc == 0 && dp.l == fl && !memcmp(dp.f, first, fl);
            mem_free(dp.f);
        }
        mem_free(first);
        mem_free(lin);
        mem_free(px);
    }
    if (arena) munmap(arena, alen);
    checkf(ok && files == 4 * STACK_WINDOWS,
           "%d files of 4 images, each encoded on a thread whose stack (and ISA-L stream) is in another 64 KiB "
           "window: the same bytes", files);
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
    test_zip_against_zlib(seed);
    test_zip_address();
    printf("# exr half: max %u ulp, %.4f %% equal over %lu channel values (%lu pixels excepted)\n", st_half.maxulp,
           st_half.values ? 100.0 * st_half.exact / st_half.values : 100.0, st_half.values, st_half.excepted);
    printf("# exr float: max %u ulp, %.4f %% equal over %lu channel values (%lu pixels excepted)\n", st_float.maxulp,
           st_float.values ? 100.0 * st_float.exact / st_float.values : 100.0, st_float.values, st_float.excepted);
    return test_report("test_exr");
}
