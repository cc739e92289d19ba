/* test_points_illcond.c -- ill-conditioned /v1/intensities points against the
 * MPFR reference (tests/ref/ref_mpfr.h), held to the contract's points bound
 * (1e-12 max(1, |v|) max(1, sqrt(n / 1e6)); api/scene-v1.1.md, "How close to
 * exact").
 *
 * The random scenes of test_phong rarely put a point where the specular term
 * is badly conditioned, and a core that computed one intermediate of that
 * term in double instead of long double passed every precision test. These
 * points are chosen to be there: R . V small and positive (the specular base
 * s = R . V, whose relative error is the absolute error of 1 - s over s),
 * with a huge specular coefficient so that the term dominates the value,
 * shininess 2 (s^2 keeps the base's error and adds none of its own), and the
 * same in scenes whose values are huge (1e180 and more) and tiny (1e-200).
 * The points are found on great circles of the sphere by bisection on
 * R . V in long double (only to place them: the reference decides what is
 * right), for target values spread log-uniformly over a band: [1e-6, 1e-4],
 * where a long double evaluation keeps well inside the bound and one double
 * intermediate (1e-16 absolute on 1 - s) is far outside it, and [1e-9, 1e-6],
 * where even long double's 5e-20 on 1 - s is up to 1e-10 relative on s: only
 * an evaluation that tracks its error (or is exact) holds the bound there.
 *
 * The scenes come through the scene layer (JSON, as a request brings them),
 * so that the defaults are the contract's. */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../ref/ref_mpfr.h"
#include "../testhelp.h"
#include "phong.h"
#include "scene.h"
#include "util/alloc.h"

/* the band of R . V the points are placed in (main sets it per run) */
static double RV_LO, RV_HI;
/* target values of R . V per bracket found on a circle */
#define TARGETS 24

typedef long double real;

static real dot3(const real a[3], const real b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static void norm3(real v[3])
{
    real n = sqrtl(dot3(v, v));
    for (int c = 0; c < 3; c++) v[c] /= n;
}

/* The geometry a point is placed by: the unit sphere at the origin, the
 * eye, and one light (a direction towards it, or its position). */
struct geom {
    real eye[3];
    bool local_viewer;
    bool directional;
    real light[3]; /* directional: the direction the light travels; else its position */
};

/* R . V at the point at angle t of the circle cos(t) a + sin(t) b; *ndl and
 * *ndv the cosines the point must keep away from 0 (lit, seen). */
static real rv_at(const struct geom *g, const real a[3], const real b[3], real t, real *ndl, real *ndv)
{
    real N[3], L[3], V[3], R[3];
    for (int c = 0; c < 3; c++) N[c] = cosl(t) * a[c] + sinl(t) * b[c];
    norm3(N);
    for (int c = 0; c < 3; c++) L[c] = g->directional ? -g->light[c] : g->light[c] - N[c];
    norm3(L);
    for (int c = 0; c < 3; c++) V[c] = g->local_viewer ? g->eye[c] - N[c] : g->eye[c];
    norm3(V);
    *ndl = dot3(N, L);
    *ndv = dot3(N, V);
    for (int c = 0; c < 3; c++) R[c] = 2 * *ndl * N[c] - L[c];
    return dot3(R, V);
}

/* Points on several great circles where R . V takes the targets; returns how
 * many were written to p (at most cap). */
static size_t place_points(const struct geom *g, double (*p)[3], size_t cap)
{
    size_t n = 0;
    unsigned seed = 12345;
    for (int circle = 0; circle < 64 && n < cap; circle++) {
        /* a random great circle: a, b orthonormal */
        real a[3], b[3], tmp[3];
        for (int c = 0; c < 3; c++) {
            seed = seed * 1103515245u + 12345u;
            a[c] = (real)((seed >> 8) & 0xffff) / 65536 - 0.5L;
            seed = seed * 1103515245u + 12345u;
            tmp[c] = (real)((seed >> 8) & 0xffff) / 65536 - 0.5L;
        }
        norm3(a);
        real k = dot3(a, tmp);
        for (int c = 0; c < 3; c++) b[c] = tmp[c] - k * a[c];
        norm3(b);
        const int steps = 4096;
        real t0 = 0, ndl, ndv;
        real f0 = rv_at(g, a, b, t0, &ndl, &ndv);
        for (int i = 1; i <= steps && n < cap; i++) {
            real t1 = 2 * 3.14159265358979323846264338327950288L * i / steps;
            real l1, v1;
            real f1 = rv_at(g, a, b, t1, &l1, &v1);
            /* a sign change of R . V on a lit, seen stretch of the circle */
            if ((f0 < 0) != (f1 < 0) && ndl > 0.05L && l1 > 0.05L && ndv > 0.05L && v1 > 0.05L) {
                real lo = f0 < 0 ? t0 : t1, hi = f0 < 0 ? t1 : t0; /* rv(lo) < 0 < rv(hi) */
                for (int k2 = 0; k2 < TARGETS && n < cap; k2++) {
                    real target = RV_LO * powl(RV_HI / RV_LO, (real)k2 / (TARGETS - 1));
                    real x = lo, y = hi; /* rv(x) < target < rv(y), if rv(hi) > target */
                    real fy = rv_at(g, a, b, y, &l1, &v1);
                    if (!(fy > target)) continue;
                    for (int it = 0; it < 200; it++) {
                        real m = (x + y) / 2;
                        real fm = rv_at(g, a, b, m, &l1, &v1);
                        if (fm < target) x = m;
                        else y = m;
                    }
                    real N[3];
                    for (int c = 0; c < 3; c++) N[c] = cosl(y) * a[c] + sinl(y) * b[c];
                    norm3(N);
                    for (int c = 0; c < 3; c++) p[n][c] = (double)N[c];
                    n++;
                }
            }
            t0 = t1;
            f0 = f1;
            ndl = l1;
            ndv = v1;
        }
    }
    return n;
}

/* One scene: its JSON (the geometry above, the rest in MATERIAL and MODEL)
 * parsed, its points placed, shaded and compared with the reference.
 * Returns the number of values over the bound. */
static int run_scene(const char *what, const struct geom *g, const char *material, size_t want)
{
    char json[2048], light[256];
    if (g->directional)
        snprintf(light, sizeof light,
                 "{\"type\": \"directional\", \"direction\": [%.17Lg, %.17Lg, %.17Lg]}", g->light[0],
                 g->light[1], g->light[2]);
    else
        snprintf(light, sizeof light, "{\"type\": \"point\", \"position\": [%.17Lg, %.17Lg, %.17Lg]}",
                 g->light[0], g->light[1], g->light[2]);
    snprintf(json, sizeof json,
             "{\"sphere\": {}, \"material\": %s, \"lights\": [%s], "
             "\"camera\": {\"eye\": [%.17Lg, %.17Lg, %.17Lg]}, "
             "\"model\": {\"local_viewer\": %s}, \"points\": [[0, 0, 1]]}",
             material, light, g->eye[0], g->eye[1], g->eye[2], g->local_viewer ? "true" : "false");
    struct scene sc;
    struct problem pb = {0};
    struct limits lim = limits_default();
    if (scene_parse(json, strlen(json), SCENE_FOR_INTENSITIES, &lim, &sc, &pb) != 0) {
        checkf(0, "%s: the scene parses (%s: %s)", what, pb.pointer, pb.detail);
        return 1;
    }
    double(*p)[3] = mem_alloc(sizeof(double[3]) * want);
    size_t n = place_points(g, p, want);
    checkf(n == want, "%s: %zu points placed with R.V in [%g, %g] (want %zu)", what, n, RV_LO, RV_HI, want);
    double(*rgb)[3] = mem_alloc(sizeof(double[3]) * n);
    double(*te)[3] = mem_alloc(sizeof(double[3]) * n);
    double(*ta)[3] = mem_alloc(sizeof(double[3]) * n);
    double(*td)[3] = mem_alloc(sizeof(double[3]) * n);
    double(*ts)[3] = mem_alloc(sizeof(double[3]) * n);
    struct phong_terms terms = {te, ta, td, ts};
    phong_shade_points(&sc.core, (const double(*)[3])p, n, rgb, &terms, NULL);
    double shin = sc.core.material.shininess;
    double sc_n = fmax(1, sqrt(shin / 1e6));
    int over = 0, values = 0, exempt = 0, shown = 0;
    double worst = 0, vmin = INFINITY, vmax = 0;
    for (size_t k = 0; k < n; k++) {
        double rr[3], rt[4][3];
        ref_shade_point(&sc.core, p[k], rr, rt);
        if (ref_last_exempt()) {
            exempt++;
            continue;
        }
        for (int c = 0; c < 3; c++) {
            double got[5] = {rgb[k][c], te[k][c], ta[k][c], td[k][c], ts[k][c]};
            double ref[5] = {rr[c], rt[0][c], rt[1][c], rt[2][c], rt[3][c]};
            for (int t = 0; t < 5; t++) {
                values++;
                if (t == 4 && ref[t] > 0) {
                    vmin = fmin(vmin, ref[t]);
                    vmax = fmax(vmax, ref[t]);
                }
                double bound = 1e-12 * fmax(1, fabs(ref[t])) * sc_n;
                double err = fabs(got[t] - ref[t]);
                if (isinf(ref[t]) && got[t] == DBL_MAX) continue;
                if (err / bound > worst) worst = err / bound;
                if (!(err <= bound) || !isfinite(got[t])) {
                    over++;
                    if (shown++ < 3)
                        printf("# %s: point %zu (%.17g %.17g %.17g) channel %d term %d: %.17g, reference "
                               "%.17g (error %.3g, bound %.3g)\n",
                               what, k, p[k][0], p[k][1], p[k][2], c, t, got[t], ref[t], err, bound);
                }
            }
        }
    }
    printf("# %s: %zu points, %d values, specular terms from %.3g to %.3g, %d points exempt; worst "
           "error %.3g of the bound\n",
           what, n, values, vmin, vmax, exempt, worst);
    checkf(over == 0, "%s: every value within the points bound of the MPFR reference (%d of %d over)",
           what, over, values);
    checkf(exempt * 10 < (int)n + 10, "%s: few points are exempt (%d of %zu), the bound judged the rest",
           what, exempt, n);
    mem_free(p);
    mem_free(rgb);
    mem_free(te);
    mem_free(ta);
    mem_free(td);
    mem_free(ts);
    scene_free(&sc);
    return over;
}

int main(void)
{
    const size_t N = 600;
    /* the default camera and a directional light, local viewer */
    struct geom g1 = {{0, 0, 4}, true, true, {-1, -0.5L, -2}};
    /* a point light, the viewer at infinity */
    struct geom g2 = {{0.3L, -0.2L, 4}, false, false, {2, 3, 5}};
    /* a point light near the sphere, the eye off the axis */
    struct geom g3 = {{1.5L, 2, 3}, true, false, {-1.2L, 0.4L, 1.6L}};
    static const double bands[][2] = {{1e-6, 1e-4}, {1e-9, 1e-6}};
    for (int b = 0; b < 2; b++) {
        RV_LO = bands[b][0];
        RV_HI = bands[b][1];
        char w[7][160];
        static const char *const names[7] = {
            "specular 1e20, shininess 2, directional light, local viewer",
            "specular 1e20, shininess 2, point light, viewer at infinity",
            "specular 1e20, shininess 2, a near point light",
            "huge values: specular 1e200, shininess 2",
            "tiny values: specular 1e-200, emission 1e-300",
            "specular 1e20, shininess 3",
            "specular 1e20, shininess 2.5 (exp and log1p)",
        };
        for (int i = 0; i < 7; i++) snprintf(w[i], sizeof w[i], "R.V in [%g, %g], %s", RV_LO, RV_HI, names[i]);
        run_scene(w[0], &g1, "{\"specular\": [1e20, 1e20, 1e20], \"shininess\": 2}", N);
        run_scene(w[1], &g2, "{\"specular\": [1e20, 3e19, 1e20], \"shininess\": 2}", N);
        run_scene(w[2], &g3, "{\"specular\": [1e20, 1e20, 1e20], \"shininess\": 2, \"diffuse\": [0.5, 0.5, 0.5]}", N);
        run_scene(w[3], &g1,
                  "{\"specular\": [1e200, 1e200, 1e200], \"shininess\": 2, \"diffuse\": [1e190, 0, 1]}", N);
        run_scene(w[4], &g2,
                  "{\"specular\": [1e-200, 1e-200, 1e-200], \"shininess\": 2, \"ambient\": [0, 0, 0], "
                  "\"diffuse\": [1e-250, 0, 0], \"emission\": [1e-300, 0, 0]}",
                  N);
        run_scene(w[5], &g1, "{\"specular\": [1e20, 1e20, 1e20], \"shininess\": 3}", N);
        run_scene(w[6], &g3, "{\"specular\": [1e20, 1e20, 1e20], \"shininess\": 2.5}", N);
    }
    return test_report("test_points_illcond");
}
