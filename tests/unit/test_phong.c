/* test_phong.c -- the shading core against hand-derived values and against the
 * independent MPFR reference (tests/ref/ref_mpfr.c), with the contract's
 * bounds: points within 1e-12 max(1, |v|) max(1, sqrt(n / 1e6)); images within
 * 1 LSB and >= 99.9 % exact (silhouette pixels excepted).
 *
 * PHONG_SEED=n reproduces a run of the randomized tests (the seed is printed).
 */
#include <float.h>
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "util/alloc.h"
#include "phong.h"
#include "../testhelp.h"
#include "../ref/ref_mpfr.h"
#include "../ref/ref_cr.h"
#include "core/phong_test.h" /* the core's private pieces and test entry points, tested directly */
#include "scene.h"            /* scene_term_material: how a render gets image.term */

/* What a caller that splits an image over threads does (src/output/pipeline.c):
 * the region cut into `pieces` row ranges, here rendered one after the other,
 * with the dispatcher's test switches (opts, may be NULL) and a flag (may be
 * NULL). The core's bytes must not depend on the cut. Returns the first
 * answer that is not PHONG_OK. */
static int render_cut(const struct phong_scene *s, enum phong_path path, unsigned pieces, void *out,
                      struct phong_render_info *info, const struct phong__render_opts *opts,
                      const atomic_int *cancel)
{
    uint32_t h = s->image.region[3];
    size_t rb = phong_row_bytes(s, PHONG_OUTPUT_CODES);
    if (pieces < 1) pieces = 1;
    if (info) *info = (struct phong_render_info){PHONG_PATH_AUTO, 0};
    for (unsigned i = 0; i < pieces; i++) {
        uint32_t a = (uint32_t)((uint64_t)h * i / pieces), b = (uint32_t)((uint64_t)h * (i + 1) / pieces);
        struct phong_rows rows = {PHONG_OUTPUT_CODES, path, a, b - a, 0, cancel};
        struct phong_render_info pi = {PHONG_PATH_AUTO, 0};
        int rc = phong__render_rows_with(s, &rows, (char *)out + rb * a, &pi, opts);
        if (info) {
            info->path = pi.path;
            info->pixels_shaded += pi.pixels_shaded;
        }
        if (rc != PHONG_OK) return rc;
    }
    if (h == 0 && info) info->path = phong_choose_path(s);
    return PHONG_OK;
}

static int render_n(const struct phong_scene *s, enum phong_path path, unsigned pieces, void *out,
                    struct phong_render_info *info)
{
    return render_cut(s, path, pieces, out, info, NULL, NULL);
}

static int render_opts(const struct phong_scene *s, enum phong_path path, unsigned pieces, void *out,
                       struct phong_render_info *info, const struct phong__render_opts *opts)
{
    return render_cut(s, path, pieces, out, info, opts, NULL);
}

static int render_flag(const struct phong_scene *s, enum phong_path path, unsigned pieces, void *out,
                       struct phong_render_info *info, const atomic_int *cancel)
{
    return render_cut(s, path, pieces, out, info, NULL, cancel);
}


/* ---------- scenes ---------- */

struct tscene {
    struct phong_scene s;
    struct phong_light l[8];
};

static void set3(double *d, double a, double b, double c)
{
    d[0] = a;
    d[1] = b;
    d[2] = c;
}

/* The contract's defaults, with no lights; a w x h image. */
static void base_scene(struct tscene *t, uint32_t w, uint32_t h)
{
    memset(t, 0, sizeof *t);
    struct phong_scene *s = &t->s;
    s->radius = 1;
    set3(s->material.ambient, 0.2, 0.2, 0.2);
    set3(s->material.diffuse, 0.8, 0.8, 0.8);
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
    s->image.bit_depth = 8;
    s->image.encoding = PHONG_ENCODING_LINEAR;
    s->image.region[2] = w;
    s->image.region[3] = h;
    s->lights = t->l;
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

/* the contract's default lights: ambient 0.2 and a white light from the eye */
static void default_lights(struct tscene *t)
{
    struct phong_light *a = add_light(t, PHONG_LIGHT_AMBIENT);
    set3(a->color, 0.2, 0.2, 0.2);
    set3(a->diffuse, 0, 0, 0);
    set3(a->specular, 0, 0, 0);
    struct phong_light *d = add_light(t, PHONG_LIGHT_DIRECTIONAL);
    for (int c = 0; c < 3; c++) d->direction[c] = t->s.camera.look_at[c] - t->s.camera.eye[c];
}

/* ---------- comparisons ---------- */

static double largest_exponent(const struct phong_scene *s)
{
    double n = s->material.shininess;
    for (size_t i = 0; i < s->nlights; i++)
        if (s->lights[i].type == PHONG_LIGHT_SPOT && s->lights[i].exponent > n) n = s->lights[i].exponent;
    return n;
}

static double pt_max_scaled, pt_max_abs;
static unsigned long pt_count, pt_exempt, pt_exempt_over, pt_cr_count, pt_cr_bad;

/* Checks n points against the reference; returns the number of failures. */
static int check_points(const struct phong_scene *s, const double (*p)[3], size_t n, const char *what)
{
    double(*rgb)[3] = mem_alloc(sizeof(double[3]) * n);
    double(*tt)[4][3] = mem_alloc(sizeof(double[4][3]) * n);
    double(*te)[3] = mem_alloc(sizeof(double[3]) * n);
    double(*ta)[3] = mem_alloc(sizeof(double[3]) * n);
    double(*td)[3] = mem_alloc(sizeof(double[3]) * n);
    double(*ts)[3] = mem_alloc(sizeof(double[3]) * n);
    struct phong_terms terms = {te, ta, td, ts};
    phong_shade_points(s, p, n, rgb, &terms, NULL);
    double nn = largest_exponent(s);
    double sc = fmax(1, sqrt(nn / 1e6));
    int bad = 0;
    for (size_t k = 0; k < n; k++) {
        double rr[3], rt[4][3];
        ref_shade_point(s, p[k], rr, rt);
        int ex = ref_last_exempt();
        pt_count++;
        if (ex) pt_exempt++;
        for (int c = 0; c < 3; c++) {
            double got[5] = {rgb[k][c], te[k][c], ta[k][c], td[k][c], ts[k][c]};
            double want[5] = {rr[c], rt[0][c], rt[1][c], rt[2][c], rt[3][c]};
            for (int t = 0; t < 5; t++) {
                if (!isfinite(got[t])) {
                    if (bad++ < 5) checkf(0, "%s: point %zu channel %d term %d is finite (got %g)", what, k, c, t, got[t]);
                    continue;
                }
                if (isinf(want[t]) && got[t] == DBL_MAX) continue; /* beyond double: DBL_MAX */
                if (ex) {
                    /* the contract lets these take either side; counted only */
                    if (!(fabs(got[t] - want[t]) <= 1e-12 * fmax(1, fabs(want[t])) * sc)) pt_exempt_over++;
                    continue;
                }
                double err = fabs(got[t] - want[t]);
                double bound = 1e-12 * fmax(1, fabs(want[t])) * sc;
                double scaled = err / bound;
                if (scaled > pt_max_scaled) pt_max_scaled = scaled;
                if (err / fmax(1, fabs(want[t])) > pt_max_abs) {
                    pt_max_abs = err / fmax(1, fabs(want[t]));
                    if (getenv("PHONG_TRACE_MAX"))
                        printf("# new max %.3g: %s point %zu ch %d term %d: %.17g vs %.17g\n", pt_max_abs, what, k, c, t,
                               got[t], want[t]);
                }
                if (!(err <= bound)) {
                    if (bad++ < 5)
                        checkf(0, "%s: point %zu (%.17g %.17g %.17g) ch %d term %d: %.17g vs reference %.17g (err %.3g, bound %.3g)",
                               what, k, p[k][0], p[k][1], p[k][2], c, t, got[t], want[t], err, bound);
                }
            }
        }
        /* 1.2: every value the exact one rounded once (ref_cr.h), on some
         * side of a discontinuity within 1e-14; a point that rounded onto
         * the centre (radius 1e-100 at 1e100) is no valid request (422) */
        if (p[k][0] == s->center[0] && p[k][1] == s->center[1] && p[k][2] == s->center[2]) continue;
        double gv[REF_CR_VALUES], wv[REF_CR_VALUES];
        for (int c = 0; c < 3; c++) {
            gv[c] = rgb[k][c];
            gv[3 + c] = te[k][c];
            gv[6 + c] = ta[k][c];
            gv[9 + c] = td[k][c];
            gv[12 + c] = ts[k][c];
        }
        int m = ref_cr_point(s, p[k], 0, wv), eq = memcmp(gv, wv, sizeof gv) == 0;
        for (unsigned sides = 1; !eq && m > 0 && sides < 1u << (m < 10 ? m : 10); sides++) {
            ref_cr_point(s, p[k], sides, wv);
            eq = memcmp(gv, wv, sizeof gv) == 0;
        }
        pt_cr_count++;
        if (!eq && pt_cr_bad++ < 5) {
            ref_cr_point(s, p[k], 0, wv);
            for (int i = 0; i < REF_CR_VALUES; i++)
                if (memcmp(&gv[i], &wv[i], sizeof gv[i]))
                    printf("# %s: point %zu value %d: %.17g, correctly rounded %.17g\n", what, k, i, gv[i], wv[i]);
        }
    }
    mem_free(rgb);
    mem_free(tt);
    mem_free(te);
    mem_free(ta);
    mem_free(td);
    mem_free(ts);
    return bad;
}

struct imgstat {
    unsigned long values, exact, excepted;
    unsigned maxlsb;
};
static struct imgstat st_double, st_float;

static unsigned px_get(const struct phong_scene *s, const void *buf, size_t idx)
{
    return s->image.bit_depth == 8 ? ((const uint8_t *)buf)[idx] : ((const uint16_t *)buf)[idx];
}

/* Renders with path and compares with the reference image ref. Returns 1 if
 * the bound holds. */
static int check_image_path(const struct phong_scene *s, enum phong_path path, const void *ref,
                            const char *what, enum phong_path *used)
{
    size_t bytes = phong_image_bytes(s);
    void *img = mem_alloc(bytes);
    struct phong_render_info info;
    int rc = render_n(s, path, 2, img, &info);
    *used = info.path;
    {
        /* the span culling never changes a pixel */
        void *nc = mem_alloc(bytes);
        render_opts(s, path, 1, nc, NULL, &(struct phong__render_opts){.no_cull = true});
        checkf(memcmp(nc, img, bytes) == 0, "%s [%s]: culling changes no pixel", what, phong_path_name(info.path));
        mem_free(nc);
    }
    const struct phong_image *im = &s->image;
    unsigned ch = im->alpha ? 4 : 3;
    unsigned long values = 0, exact = 0, exc = 0;
    unsigned maxd = 0, maxd_any = 0;
    for (uint32_t jj = 0; jj < im->region[3]; jj++)
        for (uint32_t ii = 0; ii < im->region[2]; ii++) {
            size_t base = ((size_t)jj * im->region[2] + ii) * ch;
            unsigned d = 0;
            for (unsigned c = 0; c < ch; c++) {
                unsigned a = px_get(s, img, base + c), b = px_get(s, ref, base + c);
                unsigned dd = a > b ? a - b : b - a;
                if (dd > d) d = dd;
            }
            if (d > 1 || (d == 1 && 0)) {
                /* only silhouette (and exactly-on-a-jump) pixels may differ by more */
                if (ref_pixel_ambiguous(s, im->region[0] + ii, im->region[1] + jj, 1e-9)) {
                    if (getenv("PHONG_TRACE_MAX"))
                        printf("# excepted: %s [%s] pixel (%u, %u) off by %u (silhouette: %d)\n", what,
                               phong_path_name(info.path), im->region[0] + ii, im->region[1] + jj, d,
                               ref_pixel_near_silhouette(s, im->region[0] + ii, im->region[1] + jj));
                    exc++;
                    continue;
                }
            }
            if (d > maxd_any) maxd_any = d;
            for (unsigned c = 0; c < ch; c++) {
                unsigned a = px_get(s, img, base + c), b = px_get(s, ref, base + c);
                values++;
                if (a == b) exact++;
                unsigned dd = a > b ? a - b : b - a;
                if (dd > maxd) maxd = dd;
            }
        }
    struct imgstat *st = info.path == PHONG_PATH_FLOAT ? &st_float : &st_double;
    st->values += values;
    st->exact += exact;
    st->excepted += exc;
    if (maxd > st->maxlsb) st->maxlsb = maxd;
    int ok = rc == 0 && maxd <= 1 && (double)exact >= 0.999 * (double)values - 1e-9 - (values < 1000 ? 1 : 0);
    checkf(ok, "%s [%s]: image within 1 LSB (max %u) and %.3f %% exact (%lu values, %lu excepted)", what,
           phong_path_name(info.path), maxd, values ? 100.0 * exact / values : 100.0, values, exc);
    mem_free(img);
    return ok;
}

/* Both paths and auto against the reference; auto must hold the bound. */
static void check_image(const struct phong_scene *s, const char *what)
{
    size_t bytes = phong_image_bytes(s);
    void *ref = mem_alloc(bytes);
    ref_render(s, ref);
    enum phong_path used;
    check_image_path(s, PHONG_PATH_DOUBLE, ref, what, &used);
    enum phong_path chosen = phong_choose_path(s);
    if (chosen == PHONG_PATH_FLOAT) {
        check_image_path(s, PHONG_PATH_FLOAT, ref, what, &used);
        checkf(used == PHONG_PATH_FLOAT, "%s: the forced float path is the one used", what);
    }
    mem_free(ref);
}

/* points spread over the sphere and clustered around a direction dir with
 * angular spread sp */
static double urand(void)
{
    return (rand() + 0.5) / ((double)RAND_MAX + 1);
}

static void rand_dir(double d[3])
{
    double z = 2 * urand() - 1, ph = 2 * M_PI * urand(), q = sqrt(fmax(0, 1 - z * z));
    set3(d, q * cos(ph), q * sin(ph), z);
}

static void make_points(const struct phong_scene *s, double (*p)[3], size_t n, const double dir[3], double sp)
{
    for (size_t k = 0; k < n; k++) {
        double d[3];
        rand_dir(d);
        double m = pow(10, 2 * urand() - 1) * s->radius; /* projected radially anyway */
        if (dir && k % 2 == 0) {
            double e = sp * pow(10, -2 * urand());
            for (int c = 0; c < 3; c++) d[c] = dir[c] + e * d[c];
        }
        for (int c = 0; c < 3; c++) p[k][c] = s->center[c] + m * d[c];
    }
}

/* the unit normal direction bisecting directions a and b (the highlight for
 * eye direction a and light direction b) */
static void bisect(const double a[3], const double b[3], double o[3])
{
    double la = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    double lb = sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
    for (int c = 0; c < 3; c++) o[c] = a[c] / la + b[c] / lb;
}

static void points_case(const struct phong_scene *s, const double dir[3], double sp, const char *what)
{
    double(*p)[3] = mem_alloc(sizeof(double[3]) * 200);
    make_points(s, p, 200, dir, sp);
    int bad = check_points(s, (const double(*)[3])p, 200, what);
    checkf(bad == 0, "%s: 200 points within the points bound of the reference", what);
    mem_free(p);
}

/* ---------- hand-derived values ---------- */

static void test_hand_values(void)
{
    struct tscene t;
    double p[1][3] = {{0, 0, 1}}, rgb[1][3];
    double e[1][3], a[1][3], d[1][3], sp[1][3];
    struct phong_terms terms = {e, a, d, sp};

    /* Lambert at 60 degrees: L at 60 deg from N = (0,0,1) gives cos 60 = 1/2 */
    base_scene(&t, 8, 8);
    set3(t.s.material.ambient, 0, 0, 0);
    set3(t.s.material.diffuse, 1, 1, 1);
    struct phong_light *l = add_light(&t, PHONG_LIGHT_DIRECTIONAL);
    set3(l->direction, -sqrt(3) / 2, 0, -0.5);
    phong_shade_points(&t.s, (const double(*)[3])p, 1, rgb, NULL, NULL);
    checkf(fabs(rgb[0][0] - 0.5) < 1e-15, "Lambert at 60 degrees is 1/2 (got %.17g)", rgb[0][0]);

    /* head-on: N = L = V, so R . V = 1 and s^n = 1 for any n */
    base_scene(&t, 8, 8);
    set3(t.s.material.ambient, 0, 0, 0);
    set3(t.s.material.diffuse, 0.25, 0.25, 0.25);
    set3(t.s.material.specular, 0.5, 0.5, 0.5);
    t.s.material.shininess = 1e9;
    l = add_light(&t, PHONG_LIGHT_DIRECTIONAL);
    set3(l->direction, 0, 0, -1);
    phong_shade_points(&t.s, (const double(*)[3])p, 1, rgb, &terms, NULL);
    checkf(d[0][0] == 0.25 && sp[0][0] == 0.5 && rgb[0][0] == 0.75,
           "head-on light N = L = V: diffuse 0.25, specular 0.5 at shininess 1e9 (got %.17g %.17g)", d[0][0], sp[0][0]);
    t.s.specular_model = PHONG_MODEL_BLINN_PHONG;
    phong_shade_points(&t.s, (const double(*)[3])p, 1, rgb, &terms, NULL);
    checkf(sp[0][0] == 0.5, "head-on light, Blinn-Phong: N . H = 1 (got %.17g)", sp[0][0]);

    /* attenuation 1 / (1 + d): a point light at distance 2 */
    base_scene(&t, 8, 8);
    set3(t.s.material.ambient, 0, 0, 0);
    set3(t.s.material.diffuse, 1, 1, 1);
    l = add_light(&t, PHONG_LIGHT_POINT);
    set3(l->position, 0, 0, 3);
    set3(l->attenuation, 1, 1, 0);
    phong_shade_points(&t.s, (const double(*)[3])p, 1, rgb, NULL, NULL);
    checkf(fabs(rgb[0][0] - 1.0 / 3) < 1e-16, "attenuation 1/(1 + d) at d = 2 is 1/3 (got %.17g)", rgb[0][0]);

    /* spot cone edge: c = cos(theta) for a spot axis tilted theta from -L */
    for (int k = 0; k < 3; k++) {
        double th = (k == 0 ? 29.9 : k == 1 ? 30.1 : 20) * M_PI / 180;
        base_scene(&t, 8, 8);
        set3(t.s.material.ambient, 0, 0, 0);
        set3(t.s.material.diffuse, 1, 1, 1);
        l = add_light(&t, PHONG_LIGHT_SPOT);
        set3(l->position, 0, 0, 3);
        set3(l->direction, 0, sin(th), -cos(th));
        l->cutoff = 30;
        l->exponent = k == 2 ? 2 : 0;
        phong_shade_points(&t.s, (const double(*)[3])p, 1, rgb, NULL, NULL);
        double want = k == 0 ? 1 : k == 1 ? 0 : cos(th) * cos(th);
        checkf(fabs(rgb[0][0] - want) < 1e-15, "spot cone 30 deg, axis at %.1f deg, exponent %g: %.17g (want %.17g)",
               th * 180 / M_PI, l->exponent, rgb[0][0], want);
    }

    /* sRGB at its break point: 12.92 * 0.0031308, and continuous there to 1e-7 */
    double b0 = phong_srgb_encode(0.0031308), b1 = phong_srgb_encode(nextafter(0.0031308, 1));
    checkf(fabs(b0 - 0.040449936) < 1e-17 && fabs(b1 - b0) < 1e-7,
           "sRGB at the break point: %.17g, just above %.17g", b0, b1);
    checkf(phong_srgb_encode(0) == 0 && phong_srgb_encode(1) == 1 && fabs(phong_srgb_encode(0.5) - 0.7353569830524495) < 1e-15,
           "sRGB of 0, 1/2 and 1");

    /* 0^0 = 1: shininess 0 gives the full specular even where R . V <= 0 */
    base_scene(&t, 8, 8);
    set3(t.s.material.ambient, 0, 0, 0);
    set3(t.s.material.diffuse, 0, 0, 0);
    set3(t.s.material.specular, 0.5, 0.5, 0.5);
    t.s.material.shininess = 0;
    l = add_light(&t, PHONG_LIGHT_DIRECTIONAL);
    set3(l->direction, 0, -1, -0.01); /* nearly grazing: R points away from V */
    phong_shade_points(&t.s, (const double(*)[3])p, 1, rgb, &terms, NULL);
    checkf(sp[0][0] == 0.5, "0^0 = 1: shininess 0 with R . V < 0 gives ks Ls (got %.17g)", sp[0][0]);
    set3(l->direction, 0, 1, 0.01); /* behind: ndl < 0, no specular leak */
    phong_shade_points(&t.s, (const double(*)[3])p, 1, rgb, &terms, NULL);
    checkf(sp[0][0] == 0 && d[0][0] == 0, "a light behind the surface: no diffuse, no specular leak (got %g)", sp[0][0]);

    /* quantisation of backgrounds whose double products with 255 are ties */
    double bgs[4] = {0.1, 0.3, 0.7, 0.9};
    unsigned want8[4] = {26, 76, 178, 230};
    for (int k = 0; k < 4; k++) {
        checkf(phong_quantize(bgs[k], 8) == want8[k], "background %.1f quantises to %u in 8 bit (got %u)", bgs[k],
               want8[k], phong_quantize(bgs[k], 8));
        for (int bits = 8; bits <= 16; bits += 8) {
            /* a 1x1 image that misses: the background through the whole path, against the reference */
            base_scene(&t, 1, 1);
            set3(t.s.camera.eye, 0, 0, 4);
            set3(t.s.camera.look_at, 0, 0, 8); /* looking away */
            set3(t.s.image.background, bgs[k], bgs[k] * 0.5, 1 - bgs[k]);
            t.s.image.bit_depth = (uint32_t)bits;
            for (int enc = 0; enc < 2; enc++) {
                t.s.image.encoding = enc ? PHONG_ENCODING_SRGB : PHONG_ENCODING_LINEAR;
                uint16_t got[4] = {0}, ref[4] = {0};
                render_n(&t.s, PHONG_PATH_AUTO, 1, got, NULL);
                ref_render(&t.s, ref);
                checkf(memcmp(got, ref, phong_image_bytes(&t.s)) == 0,
                       "background %.1f, %d bit, %s: the exactly rounded value", bgs[k], bits, enc ? "srgb" : "linear");
            }
        }
    }
    checkf(phong_quantize(0.5, 8) == 128 && phong_quantize(0.5, 16) == 32768 && phong_quantize(1, 16) == 65535 &&
               phong_quantize(0, 8) == 0,
           "exact ties round half up; 0 and 1 map to the ends");
}

/* ---------- the core's numerical pieces ---------- */

static double step_double(double v, int k)
{
    for (; k > 0; k--) v = nextafter(v, 2);
    for (; k < 0; k++) v = nextafter(v, -1);
    return v;
}

static uint32_t direct8(int srgb, double v)
{
    return phong_quantize(srgb ? phong_srgb_encode(v) : v, 8);
}

/* the float path's lookup of a float (src/core/phong_float.c f_codes) */
static uint32_t table_float(const struct phong__enc8 *t, float f)
{
    uint32_t k = t->start[(uint32_t)(f * (float)PHONG__ENC8_BUCKETS)];
    return k + (f >= t->fthr[k + 1]);
}

/* The 8-bit threshold tables give exactly phong_quantize (of phong_srgb_encode)
 * for doubles and floats: at and around every threshold, on random values,
 * and (linear, where the direct function is provably monotonic, so agreeing
 * with it at the thresholds proves the table) on every float in [0, 1] for
 * the float path's arithmetic code. */
static void test_encode_tables(void)
{
    for (int srgb = 0; srgb < 2; srgb++) {
        const struct phong__enc8 *t = phong__enc8_table(srgb);
        checkf(t->maxstep <= 1, "%s 8-bit table: at most one threshold per bucket (%u)", srgb ? "sRGB" : "linear",
               t->maxstep);
        unsigned long bad = 0, n = 0;
        for (int q = 1; q <= 255; q++) {
            for (int d = -64; d <= 64; d++) {
                double v = step_double(t->thr[q], d);
                if (!(v >= 0 && v <= 1)) continue;
                n++;
                bad += phong__encode8(t, v) != direct8(srgb, v);
            }
            float f = t->fthr[q], fp = nextafterf(f, -1.0f);
            n += 2;
            bad += direct8(srgb, (double)f) != (uint32_t)q || direct8(srgb, (double)fp) != (uint32_t)q - 1;
            for (int d = -64; d <= 64; d++) {
                float g = f;
                for (int e = 0; e < (d < 0 ? -d : d); e++) g = nextafterf(g, d < 0 ? -1.0f : 2.0f);
                if (!(g >= 0 && g <= 1)) continue;
                n++;
                bad += table_float(t, g) != direct8(srgb, (double)g);
            }
        }
        for (int k = 0; k < 200000; k++) {
            double v = k % 2 ? urand() : pow(urand(), 6);
            n += 2;
            bad += phong__encode8(t, v) != direct8(srgb, v);
            bad += table_float(t, (float)v) != direct8(srgb, (double)(float)v);
        }
        checkf(bad == 0, "%s 8-bit table equals the direct quantisation on %lu values near every threshold and at random (%lu differ)",
               srgb ? "sRGB" : "linear", n, bad);
    }
    /* every float in [0, 1]: the arithmetic linear code equals the table */
    const struct phong__enc8 *t = phong__enc8_table(false);
    unsigned long bad = 0, n = 0;
    uint32_t one;
    float onef = 1.0f;
    memcpy(&one, &onef, sizeof one);
    for (uint32_t bits = 0; bits <= one; bits++) {
        float f;
        memcpy(&f, &bits, sizeof f);
        uint32_t a = (uint32_t)(int)((double)f * 255.0 + 0.5);
        uint32_t k = t->start[(uint32_t)(f * (float)PHONG__ENC8_BUCKETS)];
        k += f >= t->fthr[k + 1];
        n++;
        bad += a != k;
    }
    checkf(bad == 0, "the float path's linear 8-bit code equals the exact quantisation on all %lu floats in [0, 1]", n);
}

/* The float path's powers (1 - omx)^n against expl(n log1pl(-omx)) in long
 * double, omx log-uniform in [1e-9, 1]: binary powering (integer n) within
 * 6.2e-8 relative (the float rounding, 2^-24, plus the powering's (n - 1)
 * 2^-53), the polynomial log/exp within 3e-7 (1 + |n log(1 - omx)|)
 * relative (a few float roundings of y = n log(1 - omx); measured up to
 * 2.3e-7 (1 + |y|)); results below 1e-30 (invisible: colour products are at most
 * 1e20 on the float path) only within 1e-30 absolute. */
static void test_float_pow(void)
{
    double ns[12] = {2, 3, 7, 30, 255, 1000, 65536, 100000, 1.5, 30.5, 1000.25, 99999.5};
    for (int i = 0; i < 12; i++) {
        double n = ns[i], worst = 0;
        int integer = n == floor(n);
        unsigned long bad = 0;
        for (int k = 0; k < 20000; k++) {
            float omx = (float)pow(10, -9 * urand());
            if (k == 0) omx = 1;
            long double y = (long double)n * log1pl(-(long double)omx);
            long double want = expl(y);
            double got = (double)phong__test_pow_float(omx, n);
            double err = fabs(got - (double)want);
            double rel = want > 1e-30L ? err / (double)want : 0;
            double bound = integer ? 6.2e-8 : 3e-7 * (1 + fabs((double)y));
            if (want > 1e-30L && rel / bound > worst) worst = rel / bound;
            if (want > 1e-30L ? !(rel <= bound) : !(err <= 1e-30)) bad++;
        }
        checkf(bad == 0, "float power (1 - omx)^%g (%s): within its bound on 20000 values (worst %.3f of it)", n,
               integer ? "binary powering" : "polynomial log/exp", worst);
    }
}

/* ---------- the hard cases ---------- */

static void hard_case(struct tscene *t, const double dir[3], double sp, const char *what, int image)
{
    points_case(&t->s, dir, sp, what);
    if (image) check_image(&t->s, what);
}

static void lit_scene(struct tscene *t, uint32_t w, uint32_t h)
{
    base_scene(t, w, h);
    set3(t->s.material.specular, 0.7, 0.6, 0.5);
    t->s.material.shininess = 20;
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

static void test_hard_cases(void)
{
    struct tscene t;
    char name[160];
    double z[3] = {0, 0, 1};

    /* grazing light: ndl within 1e-15 of 0, and exactly behind */
    base_scene(&t, 24, 24);
    set3(t.s.material.specular, 1, 1, 1);
    t.s.material.shininess = 5;
    struct phong_light *l = add_light(&t, PHONG_LIGHT_DIRECTIONAL);
    set3(l->direction, -1, 0, 0);
    {
        double p[4][3] = {{0, 0, 1}, {1e-15, 0, 1}, {-1e-15, 0, 1}, {-1, 0, 0}}, rgb[4][3], e[4][3], a[4][3], d[4][3], s[4][3];
        struct phong_terms tr = {e, a, d, s};
        phong_shade_points(&t.s, (const double(*)[3])p, 4, rgb, &tr, NULL);
        int fin = 1;
        for (int k = 0; k < 4; k++)
            for (int c = 0; c < 3; c++) fin &= isfinite(rgb[k][c]) && isfinite(s[k][c]);
        checkf(fin && s[2][0] == 0 && s[3][0] == 0 && d[3][0] == 0,
               "grazing (ndl = +-1e-15) and back lights: finite, no specular where ndl <= 0");
    }
    hard_case(&t, NULL, 0, "grazing directional light", 1);

    /* shininess 0, 1e-6, 1, 1e6, 1e9, both models, points clustered at the highlight */
    /* (30, 1000, 65536, 1e5: integer exponents, taken by binary powering in
     * the float path and the points path) */
    double shin[9] = {0, 1e-6, 1, 30, 1000, 65536, 1e5, 1e6, 1e9};
    for (int k = 0; k < 9; k++)
        for (int model = 0; model < 2; model++) {
            lit_scene(&t, 24, 24);
            t.s.material.shininess = shin[k];
            t.s.specular_model = model ? PHONG_MODEL_BLINN_PHONG : PHONG_MODEL_PHONG;
            double h[3], eye[3] = {0, 0, 4}, li[3] = {1, 1, 1};
            bisect(eye, li, h);
            snprintf(name, sizeof name, "shininess %g, %s", shin[k], model ? "blinn-phong" : "phong");
            hard_case(&t, h, 3 / sqrt(fmax(shin[k], 1)), name, 1);
        }

    /* spot exponent 0 and 1e6; cutoff 0, 90, 180 */
    double ex[2] = {0, 1e6};
    /* (0.02 degrees: a cone narrower than float can resolve, which the float
     * path once rendered at half its size; 5: the float path's narrow end) */
    double cut[6] = {0, 0.02, 5, 30, 90, 180};
    for (int k = 0; k < 2; k++)
        for (int c = 0; c < 6; c++) {
            base_scene(&t, 24, 24);
            set3(t.s.material.specular, 0.3, 0.3, 0.3);
            t.s.material.shininess = 10;
            l = add_light(&t, PHONG_LIGHT_SPOT);
            set3(l->position, 0, 0, 3);
            set3(l->direction, 0.1, 0.05, -1);
            l->exponent = ex[k];
            l->cutoff = cut[c];
            snprintf(name, sizeof name, "spot exponent %g cutoff %g", ex[k], cut[c]);
            double ax[3] = {0.1, 0.05, 1};
            hard_case(&t, ax, 3 / sqrt(fmax(ex[k], 1)), name, 1);
        }

    /* tiny spheres far away, filling the frame with a narrow fov */
    double rr[2] = {1e-3, 1}, dd[2] = {1e6, 1e8};
    for (int k = 0; k < 2; k++) {
        lit_scene(&t, 32, 32);
        t.s.radius = rr[k];
        set3(t.s.center, 1, 2, 3);
        set3(t.s.camera.eye, 1, 2, 3 + dd[k]);
        set3(t.s.camera.look_at, 1, 2, 3);
        t.s.camera.fov = 2 * atan(1.2 * rr[k] / dd[k]) * 180 / M_PI;
        t.l[1].type = PHONG_LIGHT_DIRECTIONAL;
        set3(t.l[2].position, 1 + 5 * rr[k], 2 + 5 * rr[k], 3 + 5 * rr[k]);
        set3(t.l[2].attenuation, 1, 0.1 / rr[k], 0.01 / (rr[k] * rr[k]));
        set3(t.l[3].position, 1, 2 + 5 * rr[k], 3 + 5 * rr[k]);
        snprintf(name, sizeof name, "radius %g at distance %g, narrow fov", rr[k], dd[k]);
        hard_case(&t, z, 1, name, 1);
        t.s.image.bit_depth = 16;
        snprintf(name, sizeof name, "radius %g at distance %g, narrow fov, 16 bit", rr[k], dd[k]);
        check_image(&t.s, name);
        t.s.image.bit_depth = 8;
        t.s.camera.projection = PHONG_ORTHOGRAPHIC;
        t.s.camera.view_height = 2.4 * rr[k];
        snprintf(name, sizeof name, "radius %g at distance %g, orthographic", rr[k], dd[k]);
        hard_case(&t, z, 1, name, 1);
    }

    /* radius 1e-30 and 1e30, everything scaled to match: same image as radius 1 */
    {
        struct tscene u;
        lit_scene(&u, 24, 24);
        void *img1 = mem_alloc(phong_image_bytes(&u.s)), *img2 = mem_alloc(phong_image_bytes(&u.s));
        render_n(&u.s, PHONG_PATH_DOUBLE, 1, img1, NULL);
        double sc[2] = {1e-30, 1e30};
        for (int k = 0; k < 2; k++) {
            lit_scene(&t, 24, 24);
            t.s.radius = sc[k];
            for (int c = 0; c < 3; c++) {
                t.s.camera.eye[c] *= sc[k];
                t.l[2].position[c] *= sc[k];
                t.l[3].position[c] *= sc[k];
            }
            t.l[2].attenuation[1] /= sc[k];
            t.l[2].attenuation[2] /= sc[k] * sc[k];
            snprintf(name, sizeof name, "radius %g, the scene scaled to match", sc[k]);
            hard_case(&t, z, 1, name, 1);
            render_n(&t.s, PHONG_PATH_DOUBLE, 1, img2, NULL);
            size_t n = phong_image_bytes(&u.s), same = 0;
            for (size_t i = 0; i < n; i++) same += ((uint8_t *)img1)[i] == ((uint8_t *)img2)[i];
            checkf(same >= n - n / 1000, "radius %g: the image equals the radius-1 image (%zu of %zu bytes)", sc[k], same, n);
        }
        mem_free(img1);
        mem_free(img2);
    }

    /* a light on the surface and one inside the sphere */
    lit_scene(&t, 24, 24);
    set3(t.l[2].position, 0, 0.6, 0.8);
    hard_case(&t, NULL, 0, "a point light on the surface", 1);
    {
        double p[1][3] = {{0, 0.6, 0.8}}, rgb[1][3];
        phong_shade_points(&t.s, (const double(*)[3])p, 1, rgb, NULL, NULL);
        checkf(isfinite(rgb[0][0]), "a point exactly at the light: finite (the light contributes nothing)");
    }
    set3(t.l[2].position, 0.1, 0.3, 0.2);
    hard_case(&t, NULL, 0, "a point light inside the sphere", 1);

    /* the eye inside the sphere sees the inside (N = -N0), both projections */
    lit_scene(&t, 24, 24);
    set3(t.s.camera.eye, 0.1, 0.2, 0.5);
    t.s.camera.fov = 100;
    set3(t.l[2].position, 0.1, -0.2, 0.3);
    hard_case(&t, NULL, 0, "the eye inside the sphere", 1);
    t.s.camera.projection = PHONG_ORTHOGRAPHIC;
    hard_case(&t, NULL, 0, "the eye inside the sphere, orthographic", 1);

    /* eye, light and normal aligned: R . V = 1, shininess 1e9 */
    lit_scene(&t, 24, 24);
    t.s.material.shininess = 1e9;
    t.s.nlights = 3;
    set3(t.l[2].position, 0, 0, 4);
    hard_case(&t, z, 1e-4, "eye, light and normal aligned (R . V = 1), shininess 1e9", 1);
    t.s.local_viewer = false;
    hard_case(&t, z, 1e-4, "R . V = 1 with the viewer at infinity", 1);

    /* colours far above 1, and exactly 0 */
    lit_scene(&t, 24, 24);
    set3(t.s.material.diffuse, 1e10, 0, 3);
    set3(t.s.material.specular, 0, 1e300, 0);
    set3(t.l[2].specular, 1e300, 1e300, 0);
    hard_case(&t, NULL, 0, "colours far above 1 and exactly 0", 1);

    /* the float path at the edge of its range (shininess and spot exponent up
     * to 1e5), with the highlight in view, large enough to count flips */
    double fe[4] = {100, 1e3, 1e4, 1e5};
    for (int k = 0; k < 4; k++) {
        lit_scene(&t, 48, 48);
        t.s.material.shininess = fe[k];
        set3(t.s.material.specular, 1, 1, 1);
        t.l[3].exponent = fe[k] / 100;
        t.l[3].cutoff = 60;
        set3(t.l[3].direction, 0, -5, -4);
        snprintf(name, sizeof name, "shininess %g, spot exponent %g (float range edge)", fe[k], fe[k] / 100);
        check_image(&t.s, name);
    }

    /* the extremes of the valid ranges: coordinates 1e100, radius 1e-100 */
    lit_scene(&t, 16, 16);
    t.s.radius = 1e-100;
    set3(t.s.center, 1e100, -1e100, 1e100);
    set3(t.s.camera.eye, 1e100, -1e100, 1e100 * (1 + 1e-15));
    set3(t.s.camera.look_at, 1e100, -1e100, 1e100);
    t.s.camera.fov = 1e-100;
    set3(t.l[2].position, 1e100, -1e100, 1e100);
    set3(t.l[3].position, 1e100, 1e100, 1e100);
    hard_case(&t, NULL, 0, "coordinates 1e100, radius 1e-100", 1);
    lit_scene(&t, 16, 16);
    t.s.radius = 1e100;
    set3(t.s.camera.eye, 0, 0, 1.001e100);
    t.s.camera.fov = 179.9;
    hard_case(&t, NULL, 0, "radius 1e100, the eye 1e-3 r from the surface, fov 179.9", 1);
    {
        /* exactly on the surface the inside/outside decision is the contract's
         * either-side case: only finite, complete output is asked for */
        set3(t.s.camera.eye, 0, 0, 1e100);
        uint8_t img[16 * 16 * 3];
        double p[2][3] = {{0, 0, 1e100}, {0, 1e100, 0}}, rgb[2][3];
        int rc = render_n(&t.s, PHONG_PATH_AUTO, 1, img, NULL);
        phong_shade_points(&t.s, (const double(*)[3])p, 2, rgb, NULL, NULL);
        checkf(rc == 0 && isfinite(rgb[0][0] + rgb[1][0]), "the eye exactly on the surface: renders, finite points");
    }
    lit_scene(&t, 16, 16);
    t.s.radius = 1e-100;
    set3(t.s.camera.eye, 0, 0, 4e-100);
    set3(t.l[2].position, 1e-100, 1e-100, 1e-99);
    set3(t.l[2].attenuation, 0, 0, 1e-300);
    hard_case(&t, NULL, 0, "radius 1e-100 with attenuation 1e-300 d^2", 1);

    /* 1x1, 1xN, Nx1 images, samples, alpha, srgb, 16 bit */
    uint32_t dims[4][2] = {{1, 1}, {1, 37}, {41, 1}, {17, 13}};
    for (int k = 0; k < 4; k++)
        for (int v = 0; v < 4; v++) {
            lit_scene(&t, dims[k][0], dims[k][1]);
            t.s.camera.fov = 90;
            t.s.image.samples = v == 0 ? 1 : v == 1 ? 3 : v == 2 ? 4 : 2;
            t.s.image.alpha = v >= 2;
            t.s.image.encoding = v & 1 ? PHONG_ENCODING_SRGB : PHONG_ENCODING_LINEAR;
            t.s.image.bit_depth = v == 3 ? 16 : 8;
            set3(t.s.image.background, 0.3, 0.7, 0.1);
            snprintf(name, sizeof name, "%ux%u image, %u samples, alpha %d, %s, %u bit", dims[k][0], dims[k][1],
                     t.s.image.samples, t.s.image.alpha, v & 1 ? "srgb" : "linear", t.s.image.bit_depth);
            check_image(&t.s, name);
        }
}

/* ---------- randomized ---------- */

static double lu(double lo, double hi) /* log-uniform in [10^lo, 10^hi] */
{
    return pow(10, lo + (hi - lo) * urand());
}

static void rand_color(double c[3], double scale)
{
    if (urand() < 0.05) scale *= lu(-3, 3);
    for (int i = 0; i < 3; i++) c[i] = urand() < 0.15 ? 0 : scale * urand();
}

/* A random valid scene. float_ok: keep it inside the float path's range. */
static void random_scene(struct tscene *t, int float_ok)
{
    base_scene(t, 8 + rand() % 25, 8 + rand() % 25);
    struct phong_scene *s = &t->s;
    double r = float_ok ? lu(-3, 3) : lu(-30, 30);
    s->radius = r;
    double cd[3];
    rand_dir(cd);
    double cm = float_ok ? r * lu(-1, 3) : r * lu(-1, 6);
    for (int c = 0; c < 3; c++) s->center[c] = cm * cd[c];
    double ed[3];
    rand_dir(ed);
    double dist = r * (urand() < 0.1 && !float_ok ? lu(-1, -0.05) : lu(0.1, float_ok ? 3 : 6));
    for (int c = 0; c < 3; c++) {
        s->camera.eye[c] = s->center[c] + dist * ed[c];
        s->camera.look_at[c] = s->center[c] + r * 0.3 * (urand() - 0.5);
    }
    if (!float_ok && urand() < 0.3) {
        /* the sphere off the view axis, up to far off it */
        double od[3];
        rand_dir(od);
        double off = r * lu(0, 2);
        for (int c = 0; c < 3; c++) s->camera.look_at[c] = s->center[c] + off * od[c];
    }
    rand_dir(s->camera.up);
    s->camera.projection = urand() < 0.3 ? PHONG_ORTHOGRAPHIC : PHONG_PERSPECTIVE;
    double la = 0;
    for (int c = 0; c < 3; c++) la += (s->camera.look_at[c] - s->center[c]) * (s->camera.look_at[c] - s->center[c]);
    double ang = dist > r ? asin(fmin(1, r / dist)) + atan(sqrt(la) / dist) : 0.8;
    s->camera.fov = fmin(170, 2 * ang * 180 / M_PI * (1.1 + 2 * urand()));
    s->camera.view_height = r * (2.2 + 3 * urand()) + 2 * sqrt(la);
    s->specular_model = urand() < 0.5 ? PHONG_MODEL_BLINN_PHONG : PHONG_MODEL_PHONG;
    s->local_viewer = urand() < 0.7;
    rand_color(s->material.ambient, 0.5);
    rand_color(s->material.diffuse, 1);
    rand_color(s->material.specular, 1);
    rand_color(s->material.emission, 0.1);
    double u = urand();
    if (float_ok) s->material.shininess = u < 0.2 ? 0 : lu(0, 4);
    else s->material.shininess = u < 0.1 ? 0 : u < 0.2 ? 1 : lu(-6, 9);
    int nl = rand() % 5;
    for (int k = 0; k < nl; k++) {
        enum phong_light_type ty = (enum phong_light_type)(rand() % 4);
        struct phong_light *l = add_light(t, ty);
        rand_color(l->color, 0.3);
        rand_color(l->ambient, 0.2);
        rand_color(l->diffuse, 1);
        rand_color(l->specular, 1);
        rand_dir(l->direction);
        double ld[3];
        rand_dir(ld);
        double lr = r * lu(-0.5, float_ok ? 3 : 6);
        for (int c = 0; c < 3; c++) l->position[c] = s->center[c] + lr * ld[c];
        if (ty == PHONG_LIGHT_SPOT) {
            /* point it roughly at the sphere */
            for (int c = 0; c < 3; c++) l->direction[c] = s->center[c] - l->position[c] + r * (urand() - 0.5);
            double cu = urand();
            l->cutoff = cu < 0.2 ? 180 : cu < 0.3 ? 90 : 90 * urand();
            double eu = urand();
            l->exponent = eu < 0.3 ? 0 : float_ok ? lu(0, 3) : lu(-3, 6);
        }
        l->attenuation[0] = urand() < 0.2 ? 0 : lu(-1, 0.5);
        l->attenuation[1] = urand() < 0.5 ? 0 : lu(-2, 0) / r;
        l->attenuation[2] = urand() < 0.5 && l->attenuation[0] + l->attenuation[1] > 0 ? 0 : lu(-2, 0) / (r * r);
    }
    s->image.samples = 1 + rand() % 3;
    s->image.bit_depth = float_ok || urand() < 0.6 ? 8 : 16;
    s->image.encoding = urand() < 0.5 ? PHONG_ENCODING_SRGB : PHONG_ENCODING_LINEAR;
    s->image.alpha = urand() < 0.3;
    rand_color(s->image.background, 1);
}

static void test_random(unsigned seed)
{
    srand(seed);
    char name[96];
    int bad_pts = 0;
    for (int k = 0; k < 500; k++) {
        struct tscene t;
        random_scene(&t, 0);
        double(*p)[3] = mem_alloc(sizeof(double[3]) * 40);
        make_points(&t.s, p, 40, NULL, 0);
        snprintf(name, sizeof name, "random scene %d (seed %u)", k, seed);
        bad_pts += check_points(&t.s, (const double(*)[3])p, 40, name) != 0;
        mem_free(p);
    }
    checkf(bad_pts == 0, "500 random scenes x 40 points (seed %u) within the points bound (%d scenes failed)", seed, bad_pts);
    for (int k = 0; k < 240; k++) {
        struct tscene t;
        random_scene(&t, k % 2);
        snprintf(name, sizeof name, "random image %d (seed %u, %s)", k, seed, k % 2 ? "float range" : "any");
        check_image(&t.s, name);
    }
}

/* ---------- the eye on the surface (1.1) ---------- */

/* A point of points exactly at the eye (E = P) has no viewer direction: no
 * light gives it a specular term, whatever the model and shininess (with
 * the old V = N, shininess 0 gave the full ks Ls there), while its ambient
 * and diffuse terms stay; a point beside it, or an infinite viewer, keeps
 * its specular term. */
static int eq3(const double *a, double x, double y, double z)
{
    return a[0] == x && a[1] == y && a[2] == z;
}

static void test_eye_at_point(void)
{
    static const double shins[] = {0, 1, 20, 1e6};
    for (int model = 0; model < 2; model++)
        for (size_t k = 0; k < sizeof shins / sizeof shins[0]; k++) {
            struct tscene t;
            lit_scene(&t, 8, 8);
            set3(t.s.camera.eye, 0, 0, 1); /* on the unit sphere */
            set3(t.s.camera.look_at, 0, 0, -1);
            t.s.specular_model = model ? PHONG_MODEL_BLINN_PHONG : PHONG_MODEL_PHONG;
            t.s.material.shininess = shins[k];
            struct phong_light *l = add_light(&t, PHONG_LIGHT_POINT);
            set3(l->position, 0, 0, 3); /* straight above the eye: R.V would be 1 */
            /* the eye itself, a point projecting onto it, one beside it */
            double p[3][3] = {{0, 0, 1}, {0, 0, 7}, {0, 1e-3, 1}};
            double rgb[3][3], te[3][3], ta[3][3], td[3][3], ts[3][3];
            struct phong_terms terms = {te, ta, td, ts};
            phong_shade_points(&t.s, (const double(*)[3])p, 3, rgb, &terms, NULL);
            char what[128];
            snprintf(what, sizeof what, "the eye at the point (%s, shininess %g)", model ? "Blinn-Phong" : "Phong",
                     shins[k]);
            checkf(eq3(ts[0], 0, 0, 0) && eq3(ts[1], 0, 0, 0), "%s: no specular term at E = P", what);
            /* beside the eye V is tangent (R.V ~ 0): only s^0 = 1 shows there */
            if (shins[k] == 0)
                checkf(ts[2][0] > 0, "%s: a point 1e-3 beside the eye keeps its specular term (%g)", what, ts[2][0]);
            checkf(td[0][0] > 0 && ta[0][0] > 0, "%s: ambient and diffuse stay at E = P", what);
            checkf(check_points(&t.s, (const double(*)[3])p, 3, what) == 0, "%s: the reference agrees", what);
            t.s.local_viewer = false;
            phong_shade_points(&t.s, (const double(*)[3])p, 1, rgb, &terms, NULL);
            checkf(ts[0][0] > 0, "%s, infinite viewer: V = -w, the specular term stays", what);
        }
}

/* ---------- image.term (1.1) ---------- */

static struct imgstat st_term_double, st_term_float;
static unsigned long term_images, term_float_images;

/* Each term of s alone, as a render gets it (scene_term_material: the other
 * terms' coefficients 0), on the DOUBLE path (batched and scalar: the same
 * bytes) and, where phong_choose_path picks it, the float path, against the
 * reference's own term image (ref_render_term: the term's sum in MPFR). */
static void check_term_images(const struct phong_scene *s, const char *what)
{
    static const char *const names[] = {"all", "emission", "ambient", "diffuse", "specular"};
    size_t bytes = phong_image_bytes(s);
    void *ref = mem_alloc(bytes), *a = mem_alloc(bytes), *b = mem_alloc(bytes);
    struct imgstat sd = st_double, sf = st_float;
    st_double = st_term_double;
    st_float = st_term_float;
    for (int t = 1; t <= 4; t++) {
        struct phong_scene z = *s;
        scene_term_material((enum scene_term)t, &z.material);
        ref_render_term(s, t, ref);
        char name[224];
        snprintf(name, sizeof name, "%s, term %s", what, names[t]);
        enum phong_path used;
        check_image_path(&z, PHONG_PATH_DOUBLE, ref, name, &used);
        render_n(&z, PHONG_PATH_DOUBLE, 1, a, NULL);
        render_opts(&z, PHONG_PATH_DOUBLE, 1, b, NULL, &(struct phong__render_opts){.scalar_double = true});
        checkf(memcmp(a, b, bytes) == 0, "%s: the batched and the scalar DOUBLE loop give the same bytes", name);
        term_images++;
        if (phong_choose_path(&z) == PHONG_PATH_FLOAT) {
            check_image_path(&z, PHONG_PATH_FLOAT, ref, name, &used);
            term_float_images++;
        }
    }
    st_term_double = st_double;
    st_term_float = st_float;
    st_double = sd;
    st_float = sf;
    mem_free(ref);
    mem_free(a);
    mem_free(b);
}

static void random_scene(struct tscene *t, int float_ok);

static void test_terms(unsigned seed)
{
    struct tscene t;
    char name[160];
    /* every term lit, each one clamped somewhere: emission and colours above 1 */
    lit_scene(&t, 41, 37);
    check_term_images(&t.s, "lit scene");
    lit_scene(&t, 23, 19);
    set3(t.s.material.emission, 0.3, 1.5, 0);
    set3(t.s.material.ambient, 2, 0.5, 0.1);
    set3(t.s.material.specular, 3, 1, 0.2);
    t.s.material.shininess = 1e6;
    t.s.image.samples = 3;
    t.s.image.alpha = true;
    t.s.image.encoding = PHONG_ENCODING_SRGB;
    set3(t.s.image.background, 0.3, 0.7, 0.9);
    check_term_images(&t.s, "bright lit scene, shininess 1e6, 3x3 samples, alpha, srgb");
    lit_scene(&t, 17, 29);
    t.s.specular_model = PHONG_MODEL_BLINN_PHONG;
    t.s.image.bit_depth = 16;
    t.s.material.shininess = 1e-6;
    check_term_images(&t.s, "Blinn-Phong, shininess 1e-6, 16 bit");
    /* random scenes, half of them in the float path's range */
    srand(seed + 14);
    for (int k = 0; k < 48; k++) {
        random_scene(&t, k % 2);
        snprintf(name, sizeof name, "random term image %d (seed %u, %s)", k, seed,
                 k % 2 ? "float range" : "any");
        check_term_images(&t.s, name);
    }
    checkf(term_float_images > 0, "the float path rendered some term images (%lu of %lu)", term_float_images,
           term_images);
}

/* ---------- properties ---------- */

static void test_properties(void)
{
    struct tscene t;
    /* tiles stitch bit for bit: random regions equal the full render's pixels */
    for (int v = 0; v < 4; v++) {
        lit_scene(&t, 67, 53);
        t.s.image.samples = v == 0 ? 1 : 2;
        t.s.image.alpha = v & 1;
        t.s.image.bit_depth = v == 3 ? 16 : 8;
        t.s.image.encoding = v == 2 ? PHONG_ENCODING_SRGB : PHONG_ENCODING_LINEAR;
        for (int path = 1; path <= 2; path++) {
            struct phong_scene full = t.s;
            size_t fb = phong_image_bytes(&full);
            uint8_t *img = mem_alloc(fb), *tile = mem_alloc(fb);
            render_n(&full, (enum phong_path)path, 2, img, NULL);
            unsigned ch = full.image.alpha ? 4 : 3, bpp = ch * full.image.bit_depth / 8;
            int same = 1;
            for (int k = 0; k < 12; k++) {
                struct phong_scene sub = full;
                uint32_t x0 = rand() % 67, y0 = rand() % 53;
                sub.image.region[0] = x0;
                sub.image.region[1] = y0;
                sub.image.region[2] = 1 + rand() % (67 - x0);
                sub.image.region[3] = 1 + rand() % (53 - y0);
                render_n(&sub, (enum phong_path)path, 1 + k % 3, tile, NULL);
                for (uint32_t j = 0; j < sub.image.region[3]; j++)
                    same &= memcmp(tile + (size_t)j * sub.image.region[2] * bpp,
                                   img + ((size_t)(y0 + j) * 67 + x0) * bpp, (size_t)sub.image.region[2] * bpp) == 0;
            }
            checkf(same, "12 random regions stitch bit for bit into the full image (%s path, variant %d)",
                   phong_path_name((enum phong_path)path), v);
            /* the span culling changes no pixel */
            render_opts(&full, (enum phong_path)path, 1, tile, NULL,
                               &(struct phong__render_opts){.no_cull = true});
            checkf(memcmp(img, tile, fb) == 0, "culling outside the sphere's span changes no pixel (%s path, variant %d)",
                   phong_path_name((enum phong_path)path), v);
            mem_free(img);
            mem_free(tile);
        }
    }
    /* several threads give the same bytes as one (600 x 500 samples: above
     * the size where phong_render starts threads) */
    {
        lit_scene(&t, 600, 500);
        size_t fb = phong_image_bytes(&t.s);
        uint8_t *a = mem_alloc(fb), *b = mem_alloc(fb);
        for (int path = 1; path <= 2; path++) {
            render_n(&t.s, (enum phong_path)path, 1, a, NULL);
            render_n(&t.s, (enum phong_path)path, 4, b, NULL);
            checkf(memcmp(a, b, fb) == 0, "4 threads render the same bytes as 1 (%s)", phong_path_name((enum phong_path)path));
        }
        mem_free(a);
        mem_free(b);
    }
    /* points: a large request (split over threads) gives the same bits as
     * the same points in small (single-threaded) pieces */
    {
        lit_scene(&t, 16, 16);
        size_t n = 70000;
        double(*p)[3] = mem_alloc(sizeof(double[3]) * n);
        double(*a)[3] = mem_alloc(sizeof(double[3]) * n);
        double(*b)[3] = mem_alloc(sizeof(double[3]) * n);
        double(*sa)[3] = mem_alloc(sizeof(double[3]) * n);
        double(*sb)[3] = mem_alloc(sizeof(double[3]) * n);
        make_points(&t.s, p, n, NULL, 0);
        struct phong_terms ta = {NULL, NULL, NULL, sa};
        phong_shade_points(&t.s, (const double(*)[3])p, n, a, &ta, NULL);
        for (size_t k = 0; k < n; k += 1000) {
            size_t m = n - k < 1000 ? n - k : 1000;
            struct phong_terms tk = {NULL, NULL, NULL, sb + k};
            phong_shade_points(&t.s, (const double(*)[3])(p + k), m, b + k, &tk, NULL);
        }
        checkf(memcmp(a, b, sizeof(double[3]) * n) == 0 && memcmp(sa, sb, sizeof(double[3]) * n) == 0,
               "70000 points at once (threads) equal the same points 1000 at a time");
        mem_free(p);
        mem_free(a);
        mem_free(b);
        mem_free(sa);
        mem_free(sb);
    }
    /* mirrored scene -> mirrored image (x -> -x mirrors the columns) */
    for (int path = 1; path <= 2; path++) {
        lit_scene(&t, 40, 30);
        t.s.image.samples = 2;
        struct tscene m = t;
        m.s.lights = m.l;
        for (size_t i = 0; i < m.s.nlights; i++) {
            m.l[i].position[0] = -m.l[i].position[0];
            m.l[i].direction[0] = -m.l[i].direction[0];
        }
        size_t fb = phong_image_bytes(&t.s);
        uint8_t *a = mem_alloc(fb), *b = mem_alloc(fb);
        render_n(&t.s, (enum phong_path)path, 1, a, NULL);
        render_n(&m.s, (enum phong_path)path, 1, b, NULL);
        size_t n = 0, same = 0, far = 0;
        for (uint32_t j = 0; j < 30; j++)
            for (uint32_t i = 0; i < 40; i++)
                for (int c = 0; c < 3; c++) {
                    int x = a[(j * 40 + i) * 3 + c], y = b[(j * 40 + (39 - i)) * 3 + c];
                    n++;
                    same += x == y;
                    far += abs(x - y) > 1;
                }
        checkf(far == 0 && same >= n - n / 1000, "a mirrored scene renders the mirrored image (%s: %zu of %zu equal)",
               phong_path_name((enum phong_path)path), same, n);
        mem_free(a);
        mem_free(b);
    }
    /* the path choice */
    lit_scene(&t, 16, 16);
    checkf(phong_choose_path(&t.s) == PHONG_PATH_FLOAT, "a well-conditioned 8-bit scene takes the float path");
    t.s.image.bit_depth = 16;
    checkf(phong_choose_path(&t.s) == PHONG_PATH_DOUBLE, "16 bit takes the double path");
    t.s.image.bit_depth = 8;
    t.s.material.shininess = 1e9;
    checkf(phong_choose_path(&t.s) == PHONG_PATH_DOUBLE, "shininess 1e9 takes the double path");
    t.s.material.shininess = 20;
    t.l[3].cutoff = 0.02;
    checkf(phong_choose_path(&t.s) == PHONG_PATH_DOUBLE, "a spot cone of 0.02 degrees takes the double path");
    t.l[3].cutoff = 5;
    checkf(phong_choose_path(&t.s) == PHONG_PATH_FLOAT, "a spot cone of 5 degrees keeps the float path");
    t.l[3].cutoff = 30;
    checkf(strcmp(phong_path_name(PHONG_PATH_FLOAT), "float") == 0 && strcmp(phong_path_name(PHONG_PATH_DOUBLE), "double") == 0 &&
               strcmp(phong_path_name(PHONG_PATH_AUTO), "auto") == 0,
           "path names");
}

/* the largest image the default limits allow: 4096 x 4096, spot-checked */
static void test_largest(void)
{
    struct tscene t;
    lit_scene(&t, 4096, 4096);
    t.s.image.samples = 1;
    size_t fb = phong_image_bytes(&t.s);
    uint8_t *img = mem_alloc(fb);
    struct phong_render_info info;
    int rc = render_n(&t.s, PHONG_PATH_AUTO, 2, img, &info);
    int ok = rc == 0, bad = 0;
    for (int k = 0; k < 40; k++) {
        uint32_t i = 1024 + rand() % 2048, j = 1024 + rand() % 2048;
        struct phong_scene one = t.s;
        one.image.region[0] = i;
        one.image.region[1] = j;
        one.image.region[2] = one.image.region[3] = 1;
        uint8_t ref[3];
        ref_render(&one, ref);
        const uint8_t *p = img + ((size_t)j * 4096 + i) * 3;
        for (int c = 0; c < 3; c++) bad += abs(p[c] - ref[c]) > 1;
    }
    checkf(ok && bad == 0, "a 4096x4096 image (%s path) renders, 40 pixels spot-checked against the reference",
           phong_path_name(info.path));
    mem_free(img);
}

static double now(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static void timing(void)
{
    struct tscene t;
    base_scene(&t, 1024, 1024);
    set3(t.s.material.specular, 0.5, 0.5, 0.5);
    t.s.material.shininess = 30;
    default_lights(&t);
    struct phong_light *l = add_light(&t, PHONG_LIGHT_POINT);
    set3(l->position, 3, 3, 3);
    size_t fb = phong_image_bytes(&t.s);
    void *img = mem_alloc(fb);
    /* on the calling thread: the core starts none (the pipeline's split is
     * timed by make bench) */
    for (int path = 1; path <= 2; path++)
        for (unsigned th = 1; th <= 1; th++) {
            struct phong_render_info info;
            double best = HUGE_VAL, cpu = 0;
            for (int rep = 0; rep < 3; rep++) {
                double t0 = now(CLOCK_MONOTONIC), c0 = now(CLOCK_PROCESS_CPUTIME_ID);
                render_n(&t.s, (enum phong_path)path, th, img, &info);
                double dt = now(CLOCK_MONOTONIC) - t0;
                if (dt < best) {
                    best = dt;
                    cpu = now(CLOCK_PROCESS_CPUTIME_ID) - c0;
                }
            }
            printf("# time 1024x1024 (3 lights, 1 sample) %s path, one thread: %.1f ms wall, %.1f ms cpu (best of 3; %llu pixels shaded)\n",
                   phong_path_name(info.path), best * 1e3, cpu * 1e3,
                   (unsigned long long)info.pixels_shaded);
        }
    mem_free(img);
}

/* ---------- the DOUBLE path's batched kernel (src/core/phong_dbatch.c) ----------
 *
 * The batch is the scalar DOUBLE arithmetic re-scheduled, so the claim is
 * equality: sample for sample, the batch's doubles are phong__trace_double's
 * bits, and every scene rendered on the scalar loop (scalar_double)
 * and on the default DOUBLE path gives the same bytes. A quarter of the
 * batch's images are also counted against the MPFR reference. */

/* Rows the batched kernel really rendered: mk/core.mk links this test with
 * -Wl,--wrap=phong__render_row_dbatch, so phong.c's calls come here first. */
uint64_t __real_phong__render_row_dbatch(const struct phong__ctx *x, const struct phong__out *o,
                                         uint32_t j, uint32_t c0, uint32_t c1, void *row);
uint64_t __wrap_phong__render_row_dbatch(const struct phong__ctx *x, const struct phong__out *o,
                                         uint32_t j, uint32_t c0, uint32_t c1, void *row);
static _Atomic unsigned long db_rows_called;
uint64_t __wrap_phong__render_row_dbatch(const struct phong__ctx *x, const struct phong__out *o,
                                         uint32_t j, uint32_t c0, uint32_t c1, void *row)
{
    db_rows_called++;
    return __real_phong__render_row_dbatch(x, o, j, c0, c1, row);
}

/* db_batched: scenes the gate (phong__dbatch_ok) lets into the batch;
 * db_shaded: scenes with a pixel to shade (the rest are background fill);
 * db_ran: of those, the ones whose default DOUBLE render really called the
 * batch, and whose scalar render (.scalar_double) did not */
static unsigned long db_scenes, db_batched, db_shaded, db_ran, db_values, db_diff, db_ref_values,
    db_ref_exact;

/* Renders s on the DOUBLE path by the scalar loop and by the batch (threads
 * as given); returns 1 if the bytes are equal. Counts channel differences
 * and, with ref, the batch's exact channels. */
static int dbatch_same(const struct phong_scene *s, unsigned threads, const void *ref, const char *what)
{
    size_t bytes = phong_image_bytes(s);
    void *a = mem_alloc(bytes), *b = mem_alloc(bytes);
    unsigned long rows0 = db_rows_called;
    int rc = render_opts(s, PHONG_PATH_DOUBLE, threads, a, NULL,
                                &(struct phong__render_opts){.scalar_double = true});
    unsigned long rows1 = db_rows_called;
    struct phong_render_info info = {0};
    rc |= render_n(s, PHONG_PATH_DOUBLE, threads, b, &info);
    if (info.pixels_shaded > 0) {
        db_shaded++;
        db_ran += rows1 == rows0 && db_rows_called > rows1;
    }
    struct phong__ctx x;
    phong__ctx_init(s, &x);
    db_scenes++;
    db_batched += phong__dbatch_ok(&x);
    size_t n = bytes / (s->image.bit_depth / 8);
    unsigned long diff = 0;
    for (size_t i = 0; i < n; i++) {
        diff += px_get(s, a, i) != px_get(s, b, i);
        if (ref) {
            db_ref_values++;
            db_ref_exact += px_get(s, b, i) == px_get(s, ref, i);
        }
    }
    db_values += n;
    db_diff += diff;
    int ok = rc == 0 && memcmp(a, b, bytes) == 0;
    if (!ok) checkf(0, "%s: the batched DOUBLE kernel renders the scalar loop's bytes (%lu of %zu channels differ)", what, diff, n);
    mem_free(a);
    mem_free(b);
    return ok;
}

/* 16-bit codes of the batch against phong_quantize: random values, values
 * around every kind of tie, the ends */
static void test_dbatch_quant16(void)
{
    enum { N = 200000 };
    double *v = mem_alloc(sizeof(double) * N);
    uint32_t *q = mem_alloc(sizeof(uint32_t) * N);
    int n = 0;
    double ends[] = {0, -0.0, -1, 1, 2, 1e-300, 0x1p-1074, nextafter(1, 0), 0.5, 0.3, NAN, INFINITY, -INFINITY};
    for (size_t i = 0; i < sizeof ends / sizeof ends[0]; i++) v[n++] = ends[i];
    while (n < N / 2) v[n++] = urand();
    while (n < N) {
        /* (c + 0.5) / 65535 and its neighbours: the ties of the double
         * product and the values just beside them */
        double t = (rand() % 65535 + 0.5) / 65535;
        int s = rand() % 5 - 2;
        for (int k = 0; k < s; k++) t = nextafter(t, 2);
        for (int k = 0; k > s; k--) t = nextafter(t, -1);
        v[n++] = t;
    }
    phong__test_quant16(v, q, N);
    int bad = 0, ties = 0;
    for (int i = 0; i < N; i++) {
        bad += q[i] != phong_quantize(v[i], 16);
        double p = v[i] * 65535;
        ties += v[i] > 0 && v[i] < 1 && p - floor(p) == 0.5;
    }
    checkf(bad == 0 && ties > 1000, "the batch's 16-bit codes are phong_quantize's on %d values (%d double-product ties, %d differ)",
           N, ties, bad);
    mem_free(v);
    mem_free(q);
}

/* Samples of the batch against phong__trace_double, double for double: n
 * random samples of the image (pixel offsets) and n anywhere on the screen.
 * Returns the samples that differ (hit or any colour bit). */
static unsigned long db_samples, db_hits;

static int dbatch_samples(const struct phong_scene *s, int n)
{
    struct phong__ctx x;
    phong__ctx_init(s, &x);
    if (x.overflow) return 0;
    const struct phong_image *im = &s->image;
    int bad = 0;
    for (int r = 0; r < n; r += 64) {
        double X[64], rgb[64][3], Y;
        int hit[64];
        if (r % 128 == 0) {
            /* the renderer's offsets: np pixels from a random column */
            uint32_t k = im->samples, np = 64 / k, j = rand() % im->height, q = rand() % k;
            uint32_t ia = rand() % im->width;
            Y = phong__Y(&x, j, q);
            for (uint32_t m = 0; m < 64; m++) X[m] = phong__X(&x, ia + m / k, m % k); /* beyond the width: fine */
            phong__test_dbatch_row(&x, j, q, ia, np, hit, rgb);
            for (uint32_t m = np * k; m < 64; m++) {
                X[m] = X[0];
                hit[m] = hit[0];
                memcpy(rgb[m], rgb[0], sizeof rgb[0]);
            }
        } else {
            Y = (2 * urand() - 1) * 1.2 * x.sy;
            for (int m = 0; m < 64; m++) X[m] = (2 * urand() - 1) * 1.2 * x.sx;
            phong__test_dbatch_trace(&x, X, 64, Y, hit, rgb);
        }
        for (int m = 0; m < 64; m++) {
            double c[3] = {0, 0, 0};
            int h = phong__trace_double(&x, X[m], Y, c, PHONG__CLAMPED);
            db_samples++;
            db_hits += h != 0;
            bad += (h != 0) != (hit[m] != 0) || (h && memcmp(c, rgb[m], sizeof c) != 0);
        }
    }
    return bad;
}

static void test_dbatch(unsigned seed)
{
    test_dbatch_quant16();
    {
        /* the batch skips pow_from_1m's exp(n log1p(-omx)) where n omx > 800,
         * taking it to be 0: check that on this libm, at the boundary and
         * for tiny and large omx */
        int nonzero = 0;
        for (int k = 0; k < 100000; k++) {
            double omx = k % 2 ? urand() : lu(-12, 0) * 0.999;
            double n = 800 / omx * (1 + (k % 3 ? 1e-15 : urand()));
            if (!(n * omx > 800)) continue;
            nonzero += exp(n * log1p(-omx)) != 0;
        }
        checkf(nonzero == 0, "exp(n log1p(-omx)) is 0 wherever n omx > 800 (%d of 100000 not)", nonzero);
    }
    {
        /* sample for sample: random scenes of any scale, and the scales
         * (radius 1e-150, 1e150) where every lane takes the scalar code's
         * scaled branch, integer powers that underflow below 1e-290 */
        srand(seed + 3);
        int bad = 0, badscenes = 0;
        for (int k = 0; k < 300; k++) {
            struct tscene t;
            random_scene(&t, k % 3 == 0);
            if (k % 10 == 1) t.s.material.shininess = 1000 + rand() % 9000;
            if (k % 10 == 2) t.s.material.shininess = 2 + rand() % 60;
            int b = dbatch_samples(&t.s, 512);
            bad += b;
            badscenes += b != 0;
        }
        struct tscene t;
        double radii[] = {1e-150, 1e-200, 1e150, 1e200};
        for (int k = 0; k < 4; k++) {
            lit_scene(&t, 40, 40);
            double r = radii[k];
            t.s.radius = r;
            for (int c = 0; c < 3; c++) {
                t.s.camera.eye[c] *= r;
                for (size_t i = 0; i < t.s.nlights; i++) t.l[i].position[c] *= r;
            }
            for (size_t i = 0; i < t.s.nlights; i++) {
                t.l[i].attenuation[1] /= r;
                t.l[i].attenuation[2] /= r * r;
            }
            int b = dbatch_samples(&t.s, 1024);
            bad += b;
            badscenes += b != 0;
        }
        checkf(bad == 0, "the batched DOUBLE kernel gives phong__trace_double's bits, sample for sample "
               "(%lu samples, %lu hits, %d differ in %d scenes; seed %u)", db_samples, db_hits, bad, badscenes, seed);
    }
    char name[160];
    srand(seed + 7);
    int bad = 0;
    unsigned long ran0 = db_ran, shaded0 = db_shaded, ref_values0 = db_ref_values,
                  ref_exact0 = db_ref_exact;
    /* random scenes of every kind (16 bit, samples, alpha, sRGB, spots,
     * orthographic, any scale), some wide enough for several batches a row */
    for (int k = 0; k < 400; k++) {
        struct tscene t;
        random_scene(&t, k % 3 == 0);
        struct phong_scene *s = &t.s;
        if (k % 2) s->image.bit_depth = 16;
        if (k % 5 == 0) {
            s->image.width = 70 + rand() % 130;
            s->image.height = 10 + rand() % 20;
        }
        if (k % 7 == 0) s->image.samples = 1 + rand() % 5;
        if (k % 11 == 0 && s->material.shininess > 1) s->material.shininess = floor(s->material.shininess);
        s->image.region[2] = s->image.width;
        s->image.region[3] = s->image.height;
        snprintf(name, sizeof name, "batched DOUBLE, random scene %d (seed %u, %u bit, k %u)", k, seed,
                 s->image.bit_depth, s->image.samples);
        void *ref = NULL;
        if (k % 4 == 1) {
            ref = mem_alloc(phong_image_bytes(s));
            ref_render(s, ref);
        }
        bad += !dbatch_same(s, 1, ref, name);
        mem_free(ref);
    }
    checkf(bad == 0, "400 random scenes: the batched DOUBLE kernel gives the scalar loop's bytes (seed %u, %d differ)", seed, bad);
    checkf(db_shaded - shaded0 >= 300 && db_ran - ran0 == db_shaded - shaded0,
           "and each of them with a pixel to shade (%lu of 400; at least 300) really rendered "
           "through the batched kernel, its scalar render not (%lu did)",
           db_shaded - shaded0, db_ran - ran0);
    {
        unsigned long nv = db_ref_values - ref_values0, ne = db_ref_exact - ref_exact0;
        checkf(nv > 0 && (double)ne >= 0.999 * (double)nv,
               "the quarter against MPFR: >= 99.9 %% of the batch's channel values correctly "
               "rounded, the contract's image bound (%lu of %lu)", ne, nv);
    }

    /* the scalar code's rare branches, by lane: a ray through the exact
     * centre (|p| = 0), integer powers that underflow (exp/log1p form), a
     * non-integer shininess, spot powers, a point light on the surface */
    struct tscene t;
    lit_scene(&t, 65, 33); /* odd: the middle column's ray is the axis */
    t.s.image.bit_depth = 16;
    dbatch_same(&t.s, 1, NULL, "lit scene, 16 bit") ? (void)0 : (void)bad++;
    t.s.material.shininess = 5000;
    t.l[3].exponent = 300;
    dbatch_same(&t.s, 1, NULL, "shininess 5000, spot exponent 300") ? (void)0 : (void)bad++;
    t.s.material.shininess = 37.25;
    t.l[3].exponent = 2.5;
    t.s.specular_model = PHONG_MODEL_BLINN_PHONG;
    dbatch_same(&t.s, 1, NULL, "shininess 37.25 Blinn-Phong, spot exponent 2.5") ? (void)0 : (void)bad++;
    set3(t.l[2].position, 0, 0, 1); /* on the sphere, in view */
    t.s.image.alpha = true;
    t.s.image.samples = 3;
    dbatch_same(&t.s, 1, NULL, "a point light on the surface, alpha, 3x3 samples") ? (void)0 : (void)bad++;
    t.s.camera.projection = PHONG_ORTHOGRAPHIC;
    set3(t.s.camera.eye, 0, 0, 0.5); /* the eye plane cuts the sphere */
    dbatch_same(&t.s, 1, NULL, "orthographic, eye plane through the sphere") ? (void)0 : (void)bad++;
    /* threads: 600 x 500 16-bit samples over 4 threads */
    lit_scene(&t, 600, 500);
    t.s.image.bit_depth = 16;
    t.s.image.encoding = PHONG_ENCODING_SRGB;
    dbatch_same(&t.s, 4, NULL, "600x500 sRGB 16 bit, 4 threads") ? (void)0 : (void)bad++;
    {
        size_t fb = phong_image_bytes(&t.s);
        void *a = mem_alloc(fb), *b = mem_alloc(fb);
        render_n(&t.s, PHONG_PATH_DOUBLE, 1, a, NULL);
        render_n(&t.s, PHONG_PATH_DOUBLE, 4, b, NULL);
        checkf(memcmp(a, b, fb) == 0, "the batched DOUBLE kernel: 4 threads render the same bytes as 1 (16 bit sRGB)");
        mem_free(a);
        mem_free(b);
    }
    /* the gate: the batch covers every scene but those with more lights
     * than the table (and absurd radii); the rest keep the scalar loop */
    {
        struct phong__ctx x;
        lit_scene(&t, 16, 16);
        t.s.image.bit_depth = 16;
        phong__ctx_init(&t.s, &x);
        int ok1 = phong__dbatch_ok(&x);
        t.s.radius = 1e-120;
        phong__ctx_init(&t.s, &x);
        int ok2 = !phong__dbatch_ok(&x);
        checkf(ok1 && ok2, "a 16-bit scene takes the batched DOUBLE kernel, radius 1e-120 the scalar loop");
    }
    checkf(bad == 0, "the hand-made cases give the scalar loop's bytes");
    checkf(db_batched == db_scenes && db_ran == db_shaded,
           "the gate lets in every one of these scenes (%lu of %lu), and each with a pixel to "
           "shade rendered through the batch (%lu of %lu)", db_batched, db_scenes, db_ran,
           db_shaded);
    printf("# batched DOUBLE: %lu scenes (%lu batched, %lu with pixels, %lu of them seen in the batch), %lu of %lu channel values differ from the scalar loop; "
           "against MPFR %lu of %lu exact (%.4f %%)\n",
           db_scenes, db_batched, db_shaded, db_ran, db_diff, db_values, db_ref_exact, db_ref_values,
           db_ref_values ? 100.0 * db_ref_exact / db_ref_values : 100.0);
}

/* ---------- the float path's certified fallback (phong_float.c) ----------
 * The FLOAT path re-renders, with the DOUBLE path, every pixel whose code
 * float rounding could change; so its 8-bit images must equal the DOUBLE
 * path's bit for bit, whatever the scene in the float path's range. */

static int float_matches_double(const struct phong_scene *s, unsigned long *npx, unsigned long *ndiff)
{
    size_t bytes = phong_image_bytes(s);
    uint8_t *a = mem_alloc(bytes), *b = mem_alloc(bytes);
    struct phong_render_info ia, ib;
    render_n(s, PHONG_PATH_FLOAT, 2, a, &ia);
    render_n(s, PHONG_PATH_DOUBLE, 1, b, &ib);
    unsigned ch = s->image.alpha ? 4 : 3;
    size_t n = (size_t)s->image.region[2] * s->image.region[3];
    unsigned long d = 0;
    for (size_t p = 0; p < n; p++) d += memcmp(a + p * ch, b + p * ch, ch) != 0;
    *npx += n;
    *ndiff += d;
    mem_free(a);
    mem_free(b);
    return ia.path == PHONG_PATH_FLOAT && ib.path == PHONG_PATH_DOUBLE && d == 0;
}

static void test_float_equals_double(unsigned seed)
{
    srand(seed + 7);
    unsigned long npx = 0, ndiff = 0;
    int scenes = 0, bad = 0;
    for (int k = 0; k < 300; k++) {
        struct tscene t;
        random_scene(&t, 1);
        uint32_t w = 64 + rand() % 97, h = 64 + rand() % 97;
        t.s.image.width = t.s.image.region[2] = w;
        t.s.image.height = t.s.image.region[3] = h;
        if (phong_choose_path(&t.s) != PHONG_PATH_FLOAT) continue;
        scenes++;
        if (!float_matches_double(&t.s, &npx, &ndiff)) {
            bad++;
            printf("# float != double: random scene %d (seed %u)\n", k, seed);
        }
    }
    checkf(bad == 0 && scenes >= 200,
           "%d random float-range scenes (seed %u): the float path's image is the double path's bit for bit (%lu of %lu pixels differ)",
           scenes, seed, ndiff, npx);
    /* the default-like scene at 256^2, in each output variant, and at high shininess */
    npx = ndiff = 0;
    bad = 0;
    for (int v = 0; v < 6; v++) {
        struct tscene t;
        lit_scene(&t, 512, 512);
        t.s.image.samples = v == 1 || v == 3 ? 2 : v == 4 ? 3 : 1;
        t.s.image.alpha = v == 2 || v == 3;
        t.s.image.encoding = v == 4 || v == 5 ? PHONG_ENCODING_SRGB : PHONG_ENCODING_LINEAR;
        if (v == 5) t.s.material.shininess = 1e4;
        bad += !float_matches_double(&t.s, &npx, &ndiff);
    }
    checkf(bad == 0, "the lit scene at 512^2 (1, 2, 3 samples, alpha, sRGB, shininess 1e4): float path = double path bit for bit (%lu of %lu pixels differ)",
           ndiff, npx);
}

/* Integer spot exponents up to 40 take the float path's binary powering in
 * double (phong_float.c, F_SPOT_IPOW), the rest its polynomials: random
 * float-range scenes with every spot exponent an integer in [1, 48] (a few
 * above the limit), the float image the double one's bit for bit. */
static void test_float_int_spot(unsigned seed)
{
    srand(seed + 13);
    unsigned long npx = 0, ndiff = 0;
    int scenes = 0, spots = 0, bad = 0;
    for (int k = 0; k < 200; k++) {
        struct tscene t;
        random_scene(&t, 1);
        int ns = 0;
        for (size_t i = 0; i < t.s.nlights; i++)
            if (t.l[i].type == PHONG_LIGHT_SPOT) {
                t.l[i].exponent = 1 + rand() % 48;
                if (t.l[i].cutoff == 180) t.l[i].cutoff = 20 + 60 * urand();
                ns++;
            }
        if (!ns) continue;
        uint32_t w = 64 + rand() % 65, h = 64 + rand() % 65;
        t.s.image.width = t.s.image.region[2] = w;
        t.s.image.height = t.s.image.region[3] = h;
        if (phong_choose_path(&t.s) != PHONG_PATH_FLOAT) continue;
        scenes++;
        spots += ns;
        if (!float_matches_double(&t.s, &npx, &ndiff)) {
            bad++;
            printf("# float != double: integer spot exponents, random scene %d (seed %u)\n", k, seed);
        }
    }
    checkf(bad == 0 && scenes >= 50,
           "%d random float-range scenes with %d spots of integer exponents (seed %u): float image = double image (%lu of %lu pixels differ)",
           scenes, spots, seed, ndiff, npx);
}

/* ---------- the gathered DOUBLE batch (phong__render_cols_dbatch) ----------
 * The float path's fallback pixels are re-rendered as a list of columns of
 * a row: each listed pixel must get the bytes the whole-image DOUBLE render
 * gives it, and no other pixel may change. Random subsets of each row's
 * span, in shuffled order, on random scenes (1 to 3 samples, alpha, 8 and
 * 16 bit, linear and sRGB, regions), through the batch and, a pixel at a
 * time, through the scalar loop (the dispatcher's two ways). */

static int cols_same(const struct phong_scene *s, int scalar)
{
    size_t bytes = phong_image_bytes(s);
    uint8_t *ref = mem_alloc(bytes), *img = mem_alloc(bytes);
    render_n(s, PHONG_PATH_DOUBLE, 1, ref, NULL);
    memcpy(img, ref, bytes);
    struct phong__ctx x;
    phong__ctx_init(s, &x);
    phong__span_init(&x);
    struct phong__out o;
    phong__out_init(s, PHONG_OUTPUT_CODES, &o);
    const struct phong_image *im = &s->image;
    size_t rowbytes = (size_t)im->region[2] * o.ch * (o.bits / 8), pxb = (size_t)o.ch * (o.bits / 8);
    uint32_t cols[600];
    int ok = 1;
    scalar |= !phong__dbatch_ok(&x);
    for (uint32_t jj = 0; jj < im->region[3]; jj++) {
        uint32_t j = im->region[1] + jj, i0, i1, n = 0;
        phong__row_span(&x, j, &i0, &i1);
        if (i0 < im->region[0]) i0 = im->region[0];
        if (i1 > im->region[0] + im->region[2]) i1 = im->region[0] + im->region[2];
        uint8_t *row = img + rowbytes * jj;
        for (uint32_t i = i0; i < i1 && n < 600; i++)
            if (rand() % 3 == 0) {
                cols[n++] = i;
                memset(row + (size_t)(i - im->region[0]) * pxb, 0xa5, pxb); /* must be rewritten */
            }
        for (uint32_t m = n; m > 1; m--) { /* any order */
            uint32_t r = (uint32_t)rand() % m, t = cols[m - 1];
            cols[m - 1] = cols[r];
            cols[r] = t;
        }
        uint64_t got = 0;
        if (!scalar) got = n ? phong__render_cols_dbatch(&x, &o, j, cols, n, row) : 0;
        else
            for (uint32_t m = 0; m < n; m++) got += phong__render_row_scalar(&x, &o, j, cols[m], cols[m] + 1, row);
        ok &= got == n;
    }
    ok &= memcmp(ref, img, bytes) == 0;
    mem_free(ref);
    mem_free(img);
    return ok;
}

static void test_render_cols(unsigned seed)
{
    srand(seed + 11);
    int scenes = 0, bad = 0;
    for (int k = 0; k < 120; k++) {
        struct tscene t;
        random_scene(&t, k % 2);
        struct phong_image *im = &t.s.image;
        im->width = 40 + rand() % 90;
        im->height = 30 + rand() % 40;
        im->samples = 1 + rand() % 3;
        im->alpha = rand() % 3 == 0;
        im->bit_depth = rand() % 3 == 0 ? 16 : 8;
        im->encoding = rand() % 2 ? PHONG_ENCODING_SRGB : PHONG_ENCODING_LINEAR;
        im->region[0] = rand() % 2 ? (uint32_t)rand() % (im->width / 2) : 0;
        im->region[1] = rand() % 2 ? (uint32_t)rand() % (im->height / 2) : 0;
        im->region[2] = im->width - im->region[0] - (uint32_t)rand() % 5;
        im->region[3] = im->height - im->region[1];
        scenes++;
        if (!cols_same(&t.s, k % 4 == 3)) {
            bad++;
            printf("# render_cols != row render: random scene %d (seed %u)\n", k, seed);
        }
    }
    checkf(bad == 0, "%d random scenes (seed %u): the gathered DOUBLE pixels (any column order, batch and scalar) are the image's bytes",
           scenes, seed);
}

/* ---------- cancellation ---------- */

/* A flag never set changes nothing: the same bytes as phong_render, with the
 * rows cut into 8-column chunks (the smallest), on both paths, any threads,
 * full images and regions. */
static void test_cancel_same(unsigned seed)
{
    srand(seed ^ 0x5afe);
    atomic_int flag;
    atomic_init(&flag, 0);
    int bad = 0, n = 0;
    for (int k = 0; k < 80; k++) {
        struct tscene t;
        random_scene(&t, k % 2);
        struct phong_image *im = &t.s.image;
        im->width = 8 + (uint32_t)(rand() % 300);
        im->height = 4 + (uint32_t)(rand() % 12);
        im->region[0] = k % 3 == 0 ? (uint32_t)rand() % (im->width / 2) : 0;
        im->region[1] = 0;
        im->region[2] = im->width - im->region[0];
        im->region[3] = im->height;
        size_t nb = phong_image_bytes(&t.s);
        void *a = mem_alloc(nb), *b = mem_alloc(nb);
        for (int pi = 0; pi < 2; pi++) {
            enum phong_path path = pi ? PHONG_PATH_DOUBLE : PHONG_PATH_AUTO;
            struct phong_render_info ia, ib;
            render_n(&t.s, path, 1, a, &ia);
            /* chunk_work 1: every chunk is 8 columns, the smallest */
            int rc = render_cut(&t.s, path, 1 + (unsigned)(k % 3), b, &ib,
                                        &(struct phong__render_opts){.chunk_work = 1}, &flag);
            if (rc == 0 && k % 4 == 0) /* the public entry point too, with its own chunks */
                rc = render_flag(&t.s, path, 2, b, &ib, &flag);
            n++;
            if (rc != 0 || memcmp(a, b, nb) || ia.path != ib.path) {
                bad++;
                printf("# cancellable differs: scene %d (seed %u), path %s, rc %d\n", k, seed,
                       phong_path_name(path), rc);
            }
        }
        mem_free(a);
        mem_free(b);
    }
    checkf(bad == 0, "an unset cancellation flag gives phong_render's bytes (%d of %d renders differ, seed %u)",
           bad, n, seed);
}

struct canceller {
    atomic_int *flag;
    double after;     /* seconds */
    double set_at;    /* CLOCK_MONOTONIC when the flag was set */
    clockid_t render; /* the rendering thread's CPU clock */
    double cpu_at;    /* its CPU time then */
};

static void *cancel_later(void *arg)
{
    struct canceller *c = arg;
    struct timespec ts = {0, (long)(c->after * 1e9)};
    nanosleep(&ts, NULL);
    c->cpu_at = now(c->render);
    c->set_at = now(CLOCK_MONOTONIC);
    atomic_store(c->flag, 1);
    return NULL;
}

/* The worst case for a flag to be seen: the largest samples and lights
 * (16^2 samples, 64 lights), rows 4096 wide. Returns the seconds from the
 * flag being set to the render's return, or -1 if it was not cancelled; in
 * *cpu the CPU time the calling thread spent in that interval (what the
 * latency is on a core of its own; the wall time includes waiting for a
 * core on a loaded machine). In *unit the CPU time of one chunk of that
 * work on this machine (8 columns of a row, or 256 points: what the core does
 * between two looks at the flag), measured on one thread uncancelled. */
static double cancel_latency(enum phong_path path, unsigned threads, int points, double *cpu, double *unit)
{
    struct tscene t;
    base_scene(&t, 4096, 4096);
    static struct phong_light many[64];
    struct phong_scene *s = &t.s;
    for (int i = 0; i < 64; i++) {
        memset(&many[i], 0, sizeof many[i]);
        many[i].type = i % 2 ? PHONG_LIGHT_POINT : PHONG_LIGHT_DIRECTIONAL;
        set3(many[i].diffuse, 0.01, 0.01, 0.01);
        set3(many[i].specular, 0.01, 0.01, 0.01);
        set3(many[i].attenuation, 1, 0, 0);
        set3(many[i].position, 3 + i, 2, 5);
        set3(many[i].direction, -1, -1 - 0.01 * i, -2);
        many[i].cutoff = 180;
    }
    s->lights = many;
    s->nlights = 64;
    s->material.shininess = 20;
    set3(s->material.specular, 0.5, 0.5, 0.5);
    s->image.samples = 16;
    /* the sphere fills the frame: every row is a full 4096 pixels of work */
    set3(s->camera.eye, 0, 0, 1.2);
    atomic_int flag;
    atomic_init(&flag, 0);
    struct canceller c = {&flag, 0.1, 0, CLOCK_THREAD_CPUTIME_ID, 0};
    pthread_getcpuclockid(pthread_self(), &c.render);
    pthread_t th;
    if (pthread_create(&th, NULL, cancel_later, &c) != 0) return -1;
    int rc;
    double(*pts)[3] = NULL, (*rgb)[3] = NULL;
    void *px = NULL;
    if (points) {
        size_t n = 1000000;
        pts = mem_alloc(n * sizeof *pts);
        rgb = mem_alloc(n * sizeof *rgb);
        for (size_t i = 0; i < n; i++) set3(pts[i], 1 + (double)i / n, 0.5, 0.25);
        rc = phong_shade_points(s, (const double(*)[3])pts, n, rgb, NULL, &flag);
    } else {
        px = mem_alloc(phong_image_bytes(s));
        rc = render_flag(s, path, threads, px, NULL, &flag);
    }
    double end = now(CLOCK_MONOTONIC), cend = now(CLOCK_THREAD_CPUTIME_ID);
    pthread_join(th, NULL);
    *cpu = cend - c.cpu_at;
    /* the unit: the same work uncancelled, a row (or 32768 points, one
     * thread), scaled to a chunk */
    double u0 = now(CLOCK_THREAD_CPUTIME_ID);
    if (points) {
        phong_shade_points(s, (const double(*)[3])pts, 32768, rgb, NULL, NULL);
        *unit = (now(CLOCK_THREAD_CPUTIME_ID) - u0) * 256 / 32768;
    } else {
        s->image.region[0] = 0;
        s->image.region[1] = 2048;
        s->image.region[2] = 4096;
        s->image.region[3] = 1;
        phong_render(s, path, px, NULL);
        *unit = (now(CLOCK_THREAD_CPUTIME_ID) - u0) * 8 / 4096;
    }
    mem_free(px);
    mem_free(pts);
    mem_free(rgb);
    return rc == PHONG_CANCELLED ? end - c.set_at : -1;
}

static void test_cancel_latency(void)
{
    /* preset: nothing is rendered */
    struct tscene t;
    base_scene(&t, 4096, 4096);
    default_lights(&t);
    t.s.image.samples = 16;
    atomic_int flag;
    atomic_init(&flag, 1);
    void *px = mem_alloc(phong_image_bytes(&t.s));
    double t0 = now(CLOCK_PROCESS_CPUTIME_ID);
    int rc = render_flag(&t.s, PHONG_PATH_AUTO, 2, px, NULL, &flag);
    double dt = now(CLOCK_PROCESS_CPUTIME_ID) - t0;
    mem_free(px);
    /* CPU time, not wall time: a loaded machine may not run us at once */
    checkf(rc == PHONG_CANCELLED && dt < 0.01, "a flag set before the render: cancelled at once (%.3f ms CPU)",
           dt * 1e3);
    /* The bound is CPU time, 10 ms (phong.h), or 10 chunks of the work on
     * this machine where that is more (a slow machine, valgrind): the
     * latency is chunks of work, and a chunk's time is the machine's. The
     * wall time is printed, not judged (on a loaded machine it includes
     * waiting for a core); the figures go to tests/RELIABILITY.md. */
    struct { enum phong_path path; unsigned threads; int points; const char *name; } cases[] = {
        {PHONG_PATH_FLOAT, 1, 0, "float path, 1 thread"},
        {PHONG_PATH_DOUBLE, 1, 0, "double path, 1 thread"},
        {PHONG_PATH_DOUBLE, 2, 0, "double path, 2 row ranges"},
        {PHONG_PATH_AUTO, 1, 1, "1e6 points"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        double cpu = 0, unit = 0;
        double lat = cancel_latency(cases[i].path, cases[i].threads, cases[i].points, &cpu, &unit);
        double bound = fmax(0.01, 10 * unit);
        printf("# cancellation latency, 4096^2 x 16^2 samples x 64 lights, %s: %.3f ms CPU, %.3f ms wall "
               "(a chunk of the work: %.4f ms CPU)\n",
               cases[i].name, cpu * 1e3, lat * 1e3, unit * 1e3);
        checkf(lat >= 0 && cpu < bound,
               "a render cancelled mid-way stops within %.0f ms of CPU (%s: %.3f ms; %.3f ms wall)", bound * 1e3,
               cases[i].name, cpu * 1e3, lat * 1e3);
    }
}

int main(void)
{
    unsigned seed = (unsigned)time(NULL);
    const char *e = getenv("PHONG_SEED");
    if (e) seed = (unsigned)strtoul(e, NULL, 10);
    printf("# seed %u (PHONG_SEED=%u reproduces this run)\n", seed, seed);
    test_hand_values();
    test_encode_tables();
    test_float_pow();
    test_hard_cases();
    test_properties();
    test_random(seed);
    test_float_equals_double(seed);
    test_largest();
    test_dbatch(seed);
    test_render_cols(seed);
    test_float_int_spot(seed);
    test_eye_at_point();
    test_terms(seed);
    test_cancel_same(seed);
    test_cancel_latency();
    checkf(pt_cr_count > 0 && pt_cr_bad == 0,
           "every value of the %lu points the checks above shade is correctly rounded (%lu points not)", pt_cr_count,
           pt_cr_bad);
    printf("# points: max error %.3g of the contract's bound (max relative error %.3g) over %lu points (%lu exempt, of which %lu values beyond the bound)\n",
           pt_max_scaled, pt_max_abs, pt_count, pt_exempt, pt_exempt_over);
    printf("# image double: max %u LSB, %.4f %% exact over %lu channel values (%lu pixels excepted)\n", st_double.maxlsb,
           st_double.values ? 100.0 * st_double.exact / st_double.values : 100.0, st_double.values, st_double.excepted);
    printf("# image float: max %u LSB, %.4f %% exact over %lu channel values (%lu pixels excepted)\n", st_float.maxlsb,
           st_float.values ? 100.0 * st_float.exact / st_float.values : 100.0, st_float.values, st_float.excepted);
    printf("# term images (%lu, %lu on the float path): double max %u LSB, %.4f %% exact over %lu values; float max %u LSB, %.4f %% exact over %lu values\n",
           term_images, term_float_images, st_term_double.maxlsb,
           st_term_double.values ? 100.0 * st_term_double.exact / st_term_double.values : 100.0, st_term_double.values,
           st_term_float.maxlsb, st_term_float.values ? 100.0 * st_term_float.exact / st_term_float.values : 100.0,
           st_term_float.values);
    if (!getenv("PHONG_NO_TIMING")) timing();
    return test_report("test_phong");
}
