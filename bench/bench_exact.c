/* bench_exact.c -- the correctly rounded points path (issue 24) against the
 * points kernel it replaced, side by side in one process.
 *
 *   bench_exact SCENE.json [--n N] [--runs R] [--terms 0|1] [--hard 0|1]
 *
 * The baseline is bench/baseline/phong_points_1.1.c, the long double path
 * of 1.1, compiled with its entry point renamed (mk/bench.mk). Both run on
 * the calling thread (the daemon's pipeline splits large sets over its
 * pool, for both alike). The
 * two run alternately on the same N points (the scene's sphere, uniform
 * directions at 0.5 r to 2 r, as bench_core points; with --hard 1, points
 * whose directional lights graze them), R runs each, and the medians are
 * compared. Then the fraction of points whose values needed the MPFR path.
 * Prints one JSON object. Not part of the product.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "core/phong_exact.h"
#include "phong.h"
#include "scene.h"

enum phong_result base_shade_points(const struct phong_scene *s, const double (*points)[3], size_t n,
                                    double (*rgb)[3], const struct phong_terms *terms, const atomic_int *cancel);

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}
static int cmpd(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}
static uint64_t rng = 0x9E3779B97F4A7C15ull;
static double urand(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return (double)(rng >> 11) / 9007199254740992.0;
}
static const char *opt(int argc, char **argv, const char *name, const char *def)
{
    for (int i = 2; i + 1 < argc; i++)
        if (!strcmp(argv[i], name)) return argv[i + 1];
    return def;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr,
                "usage: bench_exact SCENE.json [--n N] [--runs R] [--terms 0|1] [--hard 0|1]\n");
        return 2;
    }
    FILE *f = fopen(argv[1], "rb");
    if (!f) return 2;
    static char body[1 << 20];
    size_t len = fread(body, 1, sizeof body, f);
    fclose(f);
    struct limits lim = limits_default();
    struct scene sc;
    struct problem pb = {0};
    if (scene_parse(body, len, SCENE_FOR_RENDER, &lim, &sc, &pb) != 0) {
        fprintf(stderr, "bench_exact: %s: %s\n", argv[1], pb.detail);
        return 2;
    }
    const struct phong_scene *s = &sc.core;
    size_t n = (size_t)atol(opt(argc, argv, "--n", "1000000"));
    int runs = atoi(opt(argc, argv, "--runs", "5"));
    int withterms = atoi(opt(argc, argv, "--terms", "1"));
    int hard = atoi(opt(argc, argv, "--hard", "0"));
    double(*p)[3] = malloc(sizeof(double[3]) * n);
    double(*rgb)[3] = malloc(sizeof(double[3]) * n);
    double(*t4)[3] = malloc(sizeof(double[3]) * n * 4);
    struct phong_terms terms = {t4, t4 + n, t4 + 2 * n, t4 + 3 * n};
    /* a grazing direction for --hard: every directional light's direction
     * perpendicular to the point's normal */
    double gd[3] = {0, 0, 0};
    for (size_t l = 0; l < s->nlights; l++)
        if (s->lights[l].type == PHONG_LIGHT_DIRECTIONAL)
            memcpy(gd, s->lights[l].direction, sizeof gd);
    if (hard && gd[0] == 0 && gd[1] == 0 && gd[2] == 0) {
        fprintf(stderr, "bench_exact: --hard needs a directional light in %s\n", argv[1]);
        return 2;
    }
    for (size_t i = 0; i < n; i++) {
        double z = 2 * urand() - 1, phi = 2 * M_PI * urand(), q = sqrt(1 - z * z);
        double d[3] = {q * cos(phi), q * sin(phi), z};
        if (hard) {
            /* d minus its component along gd: N perpendicular to the light */
            double g2 = gd[0] * gd[0] + gd[1] * gd[1] + gd[2] * gd[2],
                   dg = d[0] * gd[0] + d[1] * gd[1] + d[2] * gd[2];
            for (int c = 0; c < 3; c++)
                d[c] -= dg / g2 * gd[c];
        }
        double rr = s->radius * (0.5 + 1.5 * urand());
        for (int c = 0; c < 3; c++)
            p[i][c] = s->center[c] + rr * d[c];
    }
    const struct phong_terms *tp = withterms ? &terms : NULL;
    double *tb = malloc(sizeof(double) * (size_t)runs), *tn = malloc(sizeof(double) * (size_t)runs);
    for (int r = -1; r < runs; r++) {
        double a = now();
        base_shade_points(s, (const double(*)[3])p, n, rgb, tp, NULL);
        double b = now();
        phong_shade_points(s, (const double(*)[3])p, n, rgb, tp, NULL);
        double c = now();
        if (r >= 0) {
            tb[r] = b - a;
            tn[r] = c - b;
        }
    }
    qsort(tb, (size_t)runs, sizeof(double), cmpd);
    qsort(tn, (size_t)runs, sizeof(double), cmpd);
    static struct phong__exact ex;
    phong__exact_init(&ex, s);
    size_t slow = 0, mp = 0, ns = n < 200000 ? n : 200000;
    for (size_t i = 0; i < ns; i++) {
        double r3[3], t[4][3];
        unsigned w = phong__exact_point(&ex, p[i], r3, withterms ? t : NULL);
        slow += w > 0;
        mp += w > 1;
    }
    printf(
        "{\"kind\": \"exact_points\", \"scene\": \"%s\", \"n\": %zu, \"terms\": %d, \"hard\": %d, "
        "\"runs\": %d, \"base_ms\": %.3f, \"exact_ms\": %.3f, \"ratio\": %.3f, "
        "\"slow_points\": %zu, \"of\": %zu, \"slow_fraction\": %.6f, \"mpfr_points\": %zu, "
        "\"mpfr_fraction\": %.6f}\n",
        argv[1], n, withterms, hard, runs, tb[runs / 2] * 1e3, tn[runs / 2] * 1e3,
        tn[runs / 2] / tb[runs / 2], slow, ns, (double)slow / (double)ns, mp,
        (double)mp / (double)ns);
    scene_free(&sc);
    return 0;
}
