/* test_exact.c -- every number /v1/intensities gives is the exact value
 * rounded once (issue 24): phong_shade_points against ref_cr_point (MPFI
 * intervals of the contract's formulas, tests/ref/ref_cr.h), bit for bit.
 *
 * The sets: random scenes (at least 10^6 values: every light type, both
 * models, local and infinite viewers, both projections, radii from 1e-30 to
 * 1e30, shininess and exponents from 0 to 1e9, cutoffs 0, 90, near 90 and
 * 180, colours from subnormal products to 1e150); hard scenes (grazing
 * lights, eye, light and normal aligned, points on a cone's edge, steep
 * powers near their peak); every scene of examples/, bench/scenes/ and
 * tests/ that reads as an intensities or render request; and constructed
 * values: products of doubles that are exact midpoints, and sums within
 * 2^-70 of one on either side. The contract lets a point within 1e-14 of a
 * discontinuity take either side: each side the reference can take there is
 * tried (ref_cr.h). A final check shows that a value one ulp off in any of
 * the fifteen places is caught by this comparison.
 *
 * PHONG_EXACT_POINTS=n changes the random set's size (points; 15 values
 * each). The slow-path fractions are printed (figures, not checks). */
#include <cjson/cJSON.h>
#include <dirent.h>
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mpfr.h>

#include "../ref/ref_cr.h"
#include "../testhelp.h"
#include "core/phong_exact.h"
#include "phong.h"
#include "scene.h"
#include "util/alloc.h"

static uint64_t rng = 0x2545f4914f6cdd1dull;
static uint64_t next(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return rng;
}
static double uni(void) { return (double)(next() >> 11) * 0x1p-53; }
static double range(double a, double b) { return a + (b - a) * uni(); }
static double logu(double a, double b) { return exp(range(log(a), log(b))); }
static int pick(int n) { return (int)(next() % (uint64_t)n); }

static void rdir(double d[3])
{
    double l;
    do {
        for (int c = 0; c < 3; c++)
            d[c] = range(-1, 1);
        l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    } while (l < 0.1 || l > 1);
    for (int c = 0; c < 3; c++)
        d[c] /= l;
}

static int same(double a, double b) { return memcmp(&a, &b, sizeof a) == 0; }

/* values of the implementation: rgb, then terms t, channel c at 3 + 3t + c */
static void pack(const double rgb[3], double t[4][3], double v[REF_CR_VALUES])
{
    for (int c = 0; c < 3; c++) {
        v[c] = rgb[c];
        for (int k = 0; k < 4; k++)
            v[3 + 3 * k + c] = t[k][c];
    }
}

static unsigned long n_values, n_points, n_undecided, n_sides, n_amb;

/* 1 if got equals the reference's values for some allowed side */
static int matches(const struct phong_scene *s, const double p[3], const double got[REF_CR_VALUES],
                   int count)
{
    double want[REF_CR_VALUES];
    int m = ref_cr_point(s, p, 0, want);
    if (count && m < 0) n_undecided++;
    if (count && m > 0) n_amb++;
    int eq = 1;
    for (int k = 0; k < REF_CR_VALUES; k++)
        eq &= same(got[k], want[k]);
    if (eq || m <= 0) return eq;
    if (count) n_sides++;
    unsigned lim = 1u << (m < 10 ? m : 10);
    for (unsigned sides = 1; sides < lim; sides++) {
        ref_cr_point(s, p, sides, want);
        eq = 1;
        for (int k = 0; k < REF_CR_VALUES; k++)
            eq &= same(got[k], want[k]);
        if (eq) return 1;
    }
    return 0;
}

/* slow-path counts of phong__exact_point, per set */
struct slow {
    unsigned long points, slow;
    /* the double-double try (phong__exact_dd): decided every value, ran
     * and left some, sent to long double by its flags in a scene it runs */
    unsigned long dd_all, dd_some, dd_flagged;
    /* points shaded again with the double-double try switched off (the
     * first try of a CPU without FMA), and those whose bits differ */
    unsigned long ld_points, ld_differ;
    /* the four-point try (phong__exact_v) on each group of four points:
     * groups, groups its flags sent back, lanes decided, lanes left */
    unsigned long v_groups, v_flagged, v_done, v_left;
    unsigned long one_differ; /* points phong__exact_point shades otherwise */
};

static unsigned long n_bad_printed;

/* Shades n points of s with phong_shade_points (terms on) and checks each
 * against the reference; returns the failures. */
static int check_scene(const struct phong_scene *s, const double (*p)[3], size_t n,
                       const char *what, struct slow *sl)
{
    double(*rgb)[3] = mem_alloc(sizeof(double[3]) * n);
    double(*te)[3] = mem_alloc(sizeof(double[3]) * n), (*ta)[3] = mem_alloc(sizeof(double[3]) * n);
    double(*td)[3] = mem_alloc(sizeof(double[3]) * n), (*ts)[3] = mem_alloc(sizeof(double[3]) * n);
    struct phong_terms terms = {te, ta, td, ts};
    phong_shade_points(s, p, n, rgb, &terms, NULL);
    static struct phong__exact ex;
    phong__exact_init(&ex, s);
    int bad = 0;
    if (sl && ex.v_ok)
        for (size_t k = 0; k + 4 <= n; k += 4) {
            int v = phong__exact_v(&ex, &p[k], 1);
            sl->v_groups++;
            sl->v_flagged += v < 0;
            if (v >= 0)
                for (int i = 0; i < 4; i++) {
                    sl->v_done += (unsigned long)(v >> i & 1);
                    sl->v_left += (unsigned long)!(v >> i & 1);
                }
        }
    for (size_t k = 0; k < n; k++) {
        double t[4][3], got[REF_CR_VALUES];
        for (int c = 0; c < 3; c++) {
            t[0][c] = te[k][c];
            t[1][c] = ta[k][c];
            t[2][c] = td[k][c];
            t[3][c] = ts[k][c];
        }
        pack(rgb[k], t, got);
        if (sl) {
            double r2[3], t2[4][3];
            sl->points++;
            if (phong__exact_point(&ex, p[k], r2, t2)) sl->slow++;
            /* the one-point path (double-double alone) gives the bits the
             * four-point one gave */
            double g2[REF_CR_VALUES];
            pack(r2, t2, g2);
            sl->one_differ += memcmp(g2, got, sizeof g2) != 0;
            int dd = phong__exact_dd(&ex, p[k], 1);
            sl->dd_all += dd == 1;
            sl->dd_some += dd == 0;
            sl->dd_flagged += dd < 0 && ex.dd_ok;
            if (ex.dd_ok) {
                /* the same point as a machine without FMA shades it: equal
                 * to the value the reference has just been asked about */
                static struct phong__exact nofma;
                nofma = ex;
                nofma.dd_ok = false;
                double r3[3], t3[4][3], g3[REF_CR_VALUES];
                phong__exact_point(&nofma, p[k], r3, t3);
                pack(r3, t3, g3);
                sl->ld_points++;
                sl->ld_differ += memcmp(g3, got, sizeof g3) != 0;
            }
        }
        n_points++;
        n_values += REF_CR_VALUES;
        if (!matches(s, p[k], got, 1)) {
            bad++;
            if (n_bad_printed++ < 10) {
                double want[REF_CR_VALUES];
                ref_cr_point(s, p[k], 0, want);
                for (int i = 0; i < REF_CR_VALUES; i++)
                    if (!same(got[i], want[i]))
                        printf(
                            "# %s: point %zu (%.17g %.17g %.17g) value %d: got %.17g want %.17g\n",
                            what, k, p[k][0], p[k][1], p[k][2], i, got[i], want[i]);
            }
        }
    }
    free(rgb);
    free(te);
    free(ta);
    free(td);
    free(ts);
    return bad;
}

/* ---- random scenes ---- */

static const double shins[] = {0, 1e-6, 0.3, 1, 2, 5, 32, 100.5, 1000, 65536, 1e6, 1e9};
static const double expos[] = {0, 0, 0.5, 1, 2, 10, 128, 1e6};
static const double cuts[] = {0, 15, 30, 45, 60, 89.9999, 90, 90, 180, 180};

static void rcolour(double c[3], int kind)
{
    for (int i = 0; i < 3; i++) {
        switch (kind) {
        case 0:
            c[i] = range(0, 1.5);
            break;
        case 1:
            c[i] = pick(3) ? range(0, 1) : 0;
            break;
        case 2:
            c[i] = logu(1e-170, 1e-150);
            break; /* products underflow to subnormals */
        case 3:
            c[i] = logu(1e100, 1e150);
            break; /* far above 1 */
        default:
            c[i] = logu(1e-6, 1e3);
            break;
        }
    }
}

struct rscene {
    struct phong_scene s;
    struct phong_light l[4];
};

static void random_scene(struct rscene *r)
{
    memset(r, 0, sizeof *r);
    struct phong_scene *s = &r->s;
    double R = pick(3) ? 1 : logu(1e-30, 1e30);
    for (int c = 0; c < 3; c++)
        s->center[c] = pick(2) ? 0 : range(-3, 3) * R;
    s->radius = R * (pick(4) ? 1 : range(0.5, 2));
    int ck = pick(8);
    int ckind = ck < 4 ? 0 : ck < 6 ? 1 : ck == 6 ? 4 : 2 + pick(2);
    rcolour(s->material.ambient, ckind);
    rcolour(s->material.diffuse, ckind);
    rcolour(s->material.specular, ckind);
    if (!pick(3)) rcolour(s->material.emission, pick(2));
    s->material.shininess = shins[pick(sizeof shins / sizeof shins[0])];
    size_t nl = 1 + (size_t)pick(4);
    for (size_t i = 0; i < nl; i++) {
        struct phong_light *L = &r->l[i];
        L->type = (enum phong_light_type)pick(4);
        rcolour(L->color, pick(2));
        rcolour(L->ambient, pick(2));
        rcolour(L->diffuse, ckind == 2 || ckind == 3 ? ckind : 0);
        rcolour(L->specular, ckind == 2 || ckind == 3 ? ckind : 0);
        rdir(L->direction);
        double d[3];
        rdir(d);
        double dist = R * logu(0.3, 20);
        for (int c = 0; c < 3; c++)
            L->position[c] = s->center[c] + dist * d[c];
        if (L->type == PHONG_LIGHT_SPOT && pick(2))
            for (int c = 0; c < 3; c++)
                L->direction[c] = s->center[c] - L->position[c] + range(-0.3, 0.3) * R;
        L->attenuation[0] = pick(4) ? 1 : 0;
        L->attenuation[1] = pick(2) ? range(0, 1) / R : 0;
        L->attenuation[2] =
            pick(2) || L->attenuation[0] + L->attenuation[1] == 0 ? range(0.01, 1) / (R * R) : 0;
        L->cutoff = cuts[pick(sizeof cuts / sizeof cuts[0])];
        L->exponent = expos[pick(sizeof expos / sizeof expos[0])];
    }
    s->lights = r->l;
    s->nlights = nl;
    struct phong_camera *cam = &s->camera;
    cam->projection = pick(4) ? PHONG_PERSPECTIVE : PHONG_ORTHOGRAPHIC;
    double d[3];
    rdir(d);
    double ed = pick(8) ? R * logu(1.5, 50) : R * range(0.2, 0.9); /* sometimes inside */
    for (int c = 0; c < 3; c++) {
        cam->eye[c] = s->center[c] + ed * d[c];
        cam->look_at[c] = s->center[c];
    }
    cam->up[0] = d[1] - d[2];
    cam->up[1] = d[2] - d[0];
    cam->up[2] = d[0] - d[1] + 0.5;
    cam->fov = 45;
    cam->view_height = 2.5 * R;
    s->specular_model = pick(2) ? PHONG_MODEL_PHONG : PHONG_MODEL_BLINN_PHONG;
    s->local_viewer = pick(3) != 0;
    s->image.width = s->image.height = 1;
    s->image.samples = 1;
    s->image.bit_depth = 8;
}

static void random_points(const struct phong_scene *s, double (*p)[3], size_t n)
{
    for (size_t k = 0; k < n; k++) {
        double d[3];
        rdir(d);
        double f = s->radius * range(0.5, 2);
        for (int c = 0; c < 3; c++)
            p[k][c] = s->center[c] + f * d[c];
    }
}

/* ---- hard scenes: the points where the formulas are steepest or switch ---- */

static void hard_scene(struct rscene *r, int kind, double (*p)[3], size_t n)
{
    random_scene(r);
    struct phong_scene *s = &r->s;
    struct phong_light *L = &r->l[0];
    s->nlights = 1 + (size_t)pick(2);
    for (size_t k = 0; k < n; k++) {
        double N[3];
        rdir(N);
        for (int c = 0; c < 3; c++)
            p[k][c] = s->center[c] + s->radius * N[c] * range(0.5, 2);
        if (kind == 0) {
            /* a grazing directional light: every point's normal
             * perpendicular to its direction (ndl within about 1e-16 of 0),
             * with a specular term, where the light switches on */
            L->type = PHONG_LIGHT_DIRECTIONAL;
            if (k == 0) rdir(L->direction);
            double a[3], *D = L->direction;
            rdir(a);
            N[0] = D[1] * a[2] - D[2] * a[1];
            N[1] = D[2] * a[0] - D[0] * a[2];
            N[2] = D[0] * a[1] - D[1] * a[0];
            double l = sqrt(N[0] * N[0] + N[1] * N[1] + N[2] * N[2]);
            for (int c = 0; c < 3; c++) {
                p[k][c] = s->center[c] + s->radius * N[c] / l * range(0.5, 2);
                s->material.specular[c] = L->specular[c] = range(0.1, 1);
            }
            s->material.shininess = shins[pick(12)];
        }
        if (kind == 3 && k == 0) {
            /* Blinn-Phong with L + V = 0 at the point: the light shines
             * from the eye's side straight through it */
            s->specular_model = PHONG_MODEL_BLINN_PHONG;
            s->camera.projection = PHONG_PERSPECTIVE;
            s->local_viewer = true;
            L->type = PHONG_LIGHT_DIRECTIONAL;
            double P[3];
            for (int c = 0; c < 3; c++) {
                P[c] = s->center[c] + s->radius * N[c];
                p[k][c] = P[c];
                L->direction[c] = s->camera.eye[c] - P[c];
                s->material.specular[c] = L->specular[c] = range(0.1, 1);
            }
        }
        if (kind == 1) {
            /* eye, light and normal aligned: R.V = 1, the highlight's peak */
            L->type = PHONG_LIGHT_DIRECTIONAL;
            for (int c = 0; c < 3; c++) {
                L->direction[c] = -N[c];
                s->camera.eye[c] = s->center[c] + 4 * s->radius * N[c];
                s->camera.look_at[c] = s->center[c];
            }
            s->camera.projection = PHONG_PERSPECTIVE;
            s->material.shininess = shins[6 + pick(6)];
            for (int c = 0; c < 3; c++)
                p[k][c] = s->center[c] + s->radius * N[c];
            /* one point per scene here */
        }
        if (kind == 2) {
            /* a spot whose cone edge passes near the points */
            L->type = PHONG_LIGHT_SPOT;
            L->cutoff = pick(2) ? 90 : 89.9999;
            L->exponent = expos[pick(8)];
            for (int c = 0; c < 3; c++)
                L->position[c] = s->center[c] + 3 * s->radius * N[c];
            double a[3];
            rdir(a);
            L->direction[0] = N[1] * a[2] - N[2] * a[1];
            L->direction[1] = N[2] * a[0] - N[0] * a[2];
            L->direction[2] = N[0] * a[1] - N[1] * a[0];
        }
    }
}

/* ---- constructed values near and at rounding boundaries ---- */

static int constructed(void)
{
    int bad = 0;
    struct phong_light l[3];
    struct phong_scene s;
    double p[1][3] = {{0, 0, 1}};
    /* odd 54-bit integers that factor into two doubles: exact midpoints with
     * the even neighbour below and above */
    double fa[16], fb[16];
    int nodd = 0;
    for (uint64_t m = (1ull << 53) + 1; nodd < 16 && m < (1ull << 53) + 4000; m += 2)
        for (uint64_t f = 3; f < 200; f += 2)
            if (m % f == 0 && m / f < (1ull << 53)) {
                fa[nodd] = (double)f;
                fb[nodd] = (double)(m / f);
                nodd++;
                break;
            }
    check(nodd == 16, "sixteen exact midpoint products of doubles found");
    for (int i = 0; i < nodd; i++) {
        for (int scale = -1100; scale <= 0; scale += 275) {
            for (int variant = 0; variant < 8; variant++) {
                memset(&s, 0, sizeof s);
                memset(l, 0, sizeof l);
                s.radius = 1;
                s.camera.projection = PHONG_PERSPECTIVE;
                s.camera.eye[2] = 4;
                s.camera.up[1] = 1;
                s.camera.fov = 45;
                s.camera.view_height = 2.5;
                s.local_viewer = true;
                s.lights = l;
                /* a = f 2^k, b = (m / f) 2^j: a b = m 2^(k + j), scaled to
                 * about 2^scale (the first scales reach the subnormals) */
                int e = scale - 54;
                double a = ldexp(fa[i], -8), b = ldexp(fb[i], e + 8);
                l[0].type = PHONG_LIGHT_AMBIENT;
                l[1].type = PHONG_LIGHT_AMBIENT;
                l[2].type = PHONG_LIGHT_DIRECTIONAL;
                l[2].direction[2] = -1; /* N = L = V = (0, 0, 1): ndl = 1, R.V = 1 */
                for (int c = 0; c < 3; c++) {
                    s.material.ambient[c] = a;
                    l[0].color[c] = b;
                }
                s.nlights = 1;
                if (variant == 1 || variant == 2 || variant >= 6) {
                    /* the midpoint plus (or, through the attenuation, minus)
                     * about 2^-70 of itself; 2^-96 and 2^-104 (variants 6
                     * and 7) lie just outside and inside the double-double
                     * try's bound (2^-100 a step) */
                    s.nlights = 2;
                    int off = variant == 6 ? -96 : variant == 7 ? -104 : -70;
                    for (int c = 0; c < 3; c++)
                        l[1].color[c] = ldexp(b, off);
                }
                if (variant == 2) {
                    /* a point light at d = 1 with kc = 1, kq = 2^-70: att =
                     * 1 / (1 + 2^-70), just below 1 */
                    s.nlights = 3;
                    l[1].color[0] = l[1].color[1] = l[1].color[2] = 0;
                    l[2].type = PHONG_LIGHT_POINT;
                    l[2].position[2] = 2;
                    l[2].attenuation[0] = 1;
                    l[2].attenuation[2] = 0x1p-70;
                    for (int c = 0; c < 3; c++) {
                        l[2].ambient[c] = b;
                        l[0].color[c] = 0;
                    }
                }
                if (variant == 3) {
                    /* diffuse kd Ld at ndl = 1 */
                    s.nlights = 3;
                    for (int c = 0; c < 3; c++) {
                        l[0].color[c] = 0;
                        s.material.diffuse[c] = a;
                        l[2].diffuse[c] = b;
                    }
                }
                if (variant == 4) {
                    /* specular ks Ls at R.V = 1 (and N.H = 1), any shininess */
                    s.nlights = 3;
                    s.material.shininess = (double)(i % 4) * 17;
                    s.specular_model = i & 1 ? PHONG_MODEL_BLINN_PHONG : PHONG_MODEL_PHONG;
                    for (int c = 0; c < 3; c++) {
                        l[0].color[c] = 0;
                        s.material.specular[c] = a;
                        l[2].specular[c] = b;
                    }
                }
                if (variant == 5) {
                    /* emission plus the midpoint: rgb and ambient at once */
                    for (int c = 0; c < 3; c++)
                        s.material.emission[c] = ldexp(1, scale - 3);
                }
                /* in lanes 0 and 2 of a group of four (the four-point
                 * try), beside two other points of the sphere */
                double p4[4][3];
                random_points(&s, p4, 4);
                memcpy(p4[0], p[0], sizeof p4[0]);
                memcpy(p4[2], p[0], sizeof p4[2]);
                bad += check_scene(&s, (const double(*)[3])p4, 4, "constructed", NULL);
            }
        }
    }
    return bad;
}

/* ---- scenes of the tree ---- */

static char *slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *b = mem_alloc((size_t)n + 1);
    *len = fread(b, 1, (size_t)n, f);
    b[*len] = 0;
    fclose(f);
    return b;
}

static int tree_scenes(const char *dir, unsigned *nfiles, unsigned *nint)
{
    DIR *d = opendir(dir);
    if (!d) return 0;
    int bad = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.') continue;
        char path[1024];
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        size_t nl = strlen(e->d_name);
        if (e->d_type == DT_DIR) {
            if (strcmp(e->d_name, "node_modules") != 0) bad += tree_scenes(path, nfiles, nint);
            continue;
        }
        if (nl < 5 || strcmp(e->d_name + nl - 5, ".json") != 0) continue;
        size_t len;
        char *body = slurp(path, &len);
        if (!body) continue;
        /* an API case ({"endpoint", "status", "body"}): the body of a 200 */
        cJSON *j = cJSON_Parse(body);
        cJSON *jb = j ? cJSON_GetObjectItemCaseSensitive(j, "body") : NULL;
        cJSON *js = j ? cJSON_GetObjectItemCaseSensitive(j, "status") : NULL;
        if (jb && cJSON_IsObject(jb) && cJSON_IsNumber(js) && js->valuedouble == 200) {
            char *inner = cJSON_PrintUnformatted(jb);
            free(body);
            body = inner;
            len = strlen(inner);
        }
        cJSON_Delete(j);
        struct limits lim = limits_default();
        struct scene sc;
        struct problem pb = {0};
        if (scene_parse(body, len, SCENE_FOR_INTENSITIES, &lim, &sc, &pb) == 0) {
            (*nint)++;
            bad += check_scene(&sc.core, (const double(*)[3])sc.points, sc.npoints, path, NULL);
            scene_free(&sc);
        } else if (memset(&pb, 0, sizeof pb),
                   scene_parse(body, len, SCENE_FOR_RENDER, &lim, &sc, &pb) == 0) {
            /* a render scene: its sphere at 64 random points */
            (*nfiles)++;
            double(*p)[3] = mem_alloc(sizeof(double[3]) * 64);
            sc.core.material = sc.material_given;
            random_points(&sc.core, p, 64);
            bad += check_scene(&sc.core, (const double(*)[3])p, 64, path, NULL);
            free(p);
            scene_free(&sc);
        }
        free(body);
    }
    closedir(d);
    return bad;
}

/* ---- decisions on the contract's thresholds, and many lights ---- */

static void special_cases(void)
{
    /* ndl = 0 exactly, through irrational steps (N = (1, 1, 0) / sqrt 2, L
     * = (1, -1, 0) / sqrt 2): no precision proves it 0, so the 1e-14 band
     * must decide it in long double, not MPFR at its largest precision */
    struct phong_light l[70];
    memset(l, 0, sizeof l);
    struct phong_scene s;
    memset(&s, 0, sizeof s);
    s.radius = 1;
    s.camera.projection = PHONG_PERSPECTIVE;
    s.camera.eye[2] = 4;
    s.camera.up[1] = 1;
    s.camera.fov = 45;
    s.camera.view_height = 2.5;
    s.local_viewer = true;
    for (int c = 0; c < 3; c++)
        s.material.specular[c] = s.material.diffuse[c] = s.material.ambient[c] = 0.5;
    s.material.shininess = 7;
    s.lights = l;
    s.nlights = 1;
    l[0].type = PHONG_LIGHT_DIRECTIONAL;
    l[0].direction[0] = -1;
    l[0].direction[1] = 1;
    for (int c = 0; c < 3; c++)
        l[0].diffuse[c] = l[0].specular[c] = l[0].ambient[c] = 1;
    static struct phong__exact ex;
    phong__exact_init(&ex, &s);
    double p[1][3] = {{1, 1, 0}}, rgb[3], t[4][3];
    unsigned w = phong__exact_point(&ex, p[0], rgb, t);
    checkf(w < PHONG__EXACT_PREC_MAX && (w == 0 || !ex.ld_ok),
           "a light grazing a point exactly (ndl = 0 by irrational steps) is decided at once (in "
           "long double; "
           "under an emulator without it, by MPFR's first precision): got %u",
           w);
    int bad = check_scene(&s, (const double(*)[3])p, 1, "exact graze", NULL);
    checkf(bad == 0, "and correctly rounded");
    /* more lights than the prepared table (PHONG__MAXL): the rest prepared
     * per point, in every arithmetic */
    for (int i = 0; i < 70; i++) {
        l[i].type = (enum phong_light_type)(1 + i % 3);
        rdir(l[i].direction);
        rdir(l[i].position);
        for (int c = 0; c < 3; c++) {
            l[i].position[c] *= 3;
            l[i].diffuse[c] = l[i].specular[c] = l[i].ambient[c] = range(0, 0.1);
        }
        l[i].attenuation[0] = 1;
        l[i].cutoff = i % 2 ? 45 : 180;
        l[i].exponent = i % 4;
    }
    s.nlights = 70;
    double q[24][3];
    random_points(&s, q, 24);
    bad = check_scene(&s, (const double(*)[3])q, 24, "70 lights", NULL);
    checkf(bad == 0, "70 lights (beyond the prepared 64): all correctly rounded (%d points not)",
           bad);
}

/* ---- the double-double rounding tests ---- */

/* Intervals h + l +- e whose centre lies just inside a midpoint between h
 * and a neighbour (by delta, 2^-10 to 2^-45 of the gap): with e = 2 delta
 * the interval holds reals rounding to h and to the neighbour, and both
 * tests (one-point and four-point) must leave it; with e = delta / 4 it
 * rounds to h, and the one-point test must say so. Returns the failures. */
static int rounding_tests(void)
{
    int bad = 0, ran = 0;
    for (int it = 0; it < 20000; it++) {
        int clamp = it & 1, up = (it >> 1) & 1;
        double h = clamp ? range(0x1p-30, 1) : logu(1e-250, 1e300); /* delta stays normal */
        if (clamp && h >= 1) continue;
        double nb = up ? nextafter(h, HUGE_VAL) : nextafter(h, 0);
        double half = fabs(nb - h) / 2, delta = ldexp(half, -10 - pick(36));
        double l = (up ? 1 : -1) * (half - delta);
        double hs[4], ls[4], es[4], d4[4], d;
        for (int i = 0; i < 4; i++) {
            hs[i] = h;
            ls[i] = l;
            es[i] = 2 * delta;
        }
        int r = phong__exact_round_dd(h, l, 2 * delta, clamp, &d);
        if (r < 0) return -1;
        ran++;
        bad += r != 0;
        int m = phong__exact_round_v(hs, ls, es, clamp, d4);
        bad += m > 0;
        r = phong__exact_round_dd(h, l, delta / 4, clamp, &d);
        bad += !(r == 1 && same(d, h));
    }
    return ran ? bad : -1;
}

/* ---- flush-to-zero and denormals-are-zero ---- */

#if defined(__x86_64__)
#include <xmmintrin.h>
/* With MXCSR's FZ and DAZ set (as a library built with -ffast-math may
 * leave them) the double-double tries must step aside: random scenes
 * shaded so, then compared with the reference under IEEE defaults.
 * Returns the failures, or -1 when no scene took the four-point try. */
static int daz_scenes(void)
{
    int bad = 0, took = 0;
    for (int sc = 0; sc < 200; sc++) {
        struct rscene r;
        random_scene(&r);
        double p[8][3], rgb[8][3], t[4][8][3];
        random_points(&r.s, p, 8);
        struct phong_terms terms = {t[0], t[1], t[2], t[3]};
        static struct phong__exact ex;
        phong__exact_init(&ex, &r.s);
        took += ex.v_ok;
        unsigned csr = _mm_getcsr();
        _mm_setcsr(csr | 0x8040u);
        phong_shade_points(&r.s, (const double(*)[3])p, 8, rgb, &terms, NULL);
        _mm_setcsr(csr);
        for (int k = 0; k < 8; k++) {
            double tk[4][3], got[REF_CR_VALUES];
            for (int q = 0; q < 4; q++)
                memcpy(tk[q], t[q][k], sizeof tk[q]);
            pack(rgb[k], tk, got);
            bad += !matches(&r.s, p[k], got, 0);
        }
    }
    return took ? bad : -1;
}
#endif

/* ---- the comparison catches a one-ulp error ---- */

static void break_on_purpose(void)
{
    unsigned long tried = 0, caught = 0;
    for (int sc = 0; sc < 40; sc++) {
        struct rscene r;
        random_scene(&r);
        double p[4][3];
        random_points(&r.s, p, 4);
        for (int k = 0; k < 4; k++) {
            double rgb[3], t[4][3], got[REF_CR_VALUES];
            struct phong_terms terms = {&t[0], &t[1], &t[2], &t[3]};
            phong_shade_points(&r.s, (const double(*)[3]) & p[k], 1, (double(*)[3])rgb, &terms, NULL);
            pack(rgb, t, got);
            double want[REF_CR_VALUES];
            if (ref_cr_point(&r.s, p[k], 0, want) != 0) continue; /* no side choices here */
            for (int i = 0; i < REF_CR_VALUES; i++) {
                double keep = got[i];
                for (int dir = 0; dir < 2; dir++) {
                    got[i] = nextafter(keep, dir ? HUGE_VAL : -HUGE_VAL);
                    if (i < 3 && (got[i] > 1 || got[i] < 0)) continue; /* not a clamped value */
                    if (got[i] < 0) continue;
                    tried++;
                    caught += !matches(&r.s, p[k], got, 0);
                }
                got[i] = keep;
            }
        }
    }
    checkf(tried > 2000 && caught == tried,
           "a value one ulp off in any of the fifteen places is caught (%lu of %lu)", caught,
           tried);
}

int main(void)
{
    /* the points' threads call MPFR at once: its caches must be per thread */
    check(mpfr_buildopt_tls_p(), "MPFR is built thread-safe (thread-local caches)");
    const char *e = getenv("PHONG_EXACT_POINTS");
    size_t target = e ? (size_t)strtoul(e, NULL, 10) : 68000;
    struct slow srand = {0}, shard = {0};
    int bad = 0;
    unsigned long v0 = n_values;
    for (size_t done = 0; done < target;) {
        struct rscene r;
        random_scene(&r);
        size_t n = 16;
        double p[16][3];
        random_points(&r.s, p, n);
        bad += check_scene(&r.s, (const double(*)[3])p, n, "random", &srand);
        done += n;
    }
    unsigned long vr = n_values - v0;
    checkf(bad == 0,
           "random scenes: %lu values (%lu points), all correctly rounded (%d points not)", vr,
           (unsigned long)target, bad);
    checkf(vr >= 1000000 || e, "the random set has at least 10^6 values (%lu)", vr);
    bad = 0;
    for (int i = 0; i < 4000; i++) {
        struct rscene r;
        double p[4][3];
        int kind = i % 4;
        size_t n = kind == 1 ? 1 : 4;
        hard_scene(&r, kind, p, n);
        bad += check_scene(&r.s, (const double(*)[3])p, n, "hard", &shard);
    }
    checkf(bad == 0,
           "hard scenes (grazing, aligned, cone edges, L + V = 0): all correctly rounded (%d "
           "points not)",
           bad);
    bad = constructed();
    checkf(
        bad == 0,
        "constructed midpoints and near-midpoints, subnormal to 1: all correctly rounded (%d not)",
        bad);
    unsigned nf = 0, ni = 0;
    bad = tree_scenes("examples", &nf, &ni) + tree_scenes("bench/scenes", &nf, &ni) +
          tree_scenes("tests", &nf, &ni);
    checkf(bad == 0 && ni >= 3 && nf >= 10,
           "every intensities request (%u) and render scene (%u) of the tree: all correctly "
           "rounded (%d not)",
           ni, nf, bad);
    special_cases();
    {
        int rb = rounding_tests();
        checkf(rb == 0 || rb < 0,
               "the double-double rounding tests leave every interval that straddles a midpoint "
               "and round those just inside (%d wrong%s)",
               rb, rb < 0 ? "; not run: no FMA" : "");
    }
#if defined(__x86_64__)
    {
        int db = daz_scenes();
        checkf(db == 0, "with flush-to-zero and denormals-are-zero set, all correctly rounded (%d "
                        "points not)", db);
    }
#endif
    check(n_undecided == 0, "the reference decided every value by 16384 bits");
    break_on_purpose();
    /* the double-double try must carry most random points, and its flags
     * (an underflow or overflow in double) must have sent some scenes'
     * points to the long double try, so that both first tries are tested */
    checkf(srand.dd_all > srand.points / 3 && srand.dd_flagged > 0 && shard.dd_all > 0,
           "the double-double try decided %lu of %lu random points (%lu left some values, %lu "
           "flagged to long double), %lu of %lu hard ones",
           srand.dd_all, srand.points, srand.dd_some, srand.dd_flagged, shard.dd_all,
           shard.points);
    /* the four-point try ran on most random points (phong_shade_points
     * shades them in fours: the bits above are its), left some lanes to the
     * one-point path and had some groups sent back by its flags */
    checkf(srand.v_done > srand.points / 3 && srand.v_left > 0 && srand.v_flagged > 0 &&
               shard.v_done > 0,
           "the four-point try decided %lu of %lu random points (%lu left to the one-point path, "
           "%lu of %lu groups flagged), %lu hard ones",
           srand.v_done, srand.points, srand.v_left, srand.v_flagged, srand.v_groups, shard.v_done);
    checkf(srand.one_differ == 0 && shard.one_differ == 0,
           "point by point (phong__exact_point) the same bits as in fours: %lu random, %lu hard "
           "points differ",
           srand.one_differ, shard.one_differ);
    checkf(srand.ld_points > srand.points / 3 && srand.ld_differ == 0 && shard.ld_differ == 0,
           "with the double-double try off (a CPU without FMA) the long double try gives the same "
           "bits: %lu of %lu random points, %lu of %lu hard ones differ",
           srand.ld_differ, srand.ld_points, shard.ld_differ, shard.ld_points);
    printf("# past the first try: random %lu of %lu points (%.4f %%), hard %lu of %lu (%.4f "
           "%%); "
           "%lu points within 1e-14 of a discontinuity, %lu of them on the side the reference does "
           "not take first\n",
           srand.slow, srand.points, 100.0 * (double)srand.slow / (double)srand.points, shard.slow,
           shard.points, 100.0 * (double)shard.slow / (double)shard.points, n_amb, n_sides);
    return test_report("test_exact");
}
