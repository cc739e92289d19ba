/* scene_perf.c -- in-process timing of scene_parse (not part of make test).
 *
 *   make B=build/parse build/parse/tests/perf/scene_perf
 *   build/parse/tests/perf/scene_perf BODY.json [runs] [intensities|render|general]
 *
 * Prints the median, min and max wall time of scene_parse over the runs
 * (default 7) and the number of points; a problem is printed and exit 1.
 * "general" times scene_parse_general (/v1/intensities without the fast
 * points reader), for comparison.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "util/alloc.h"
#include "scene/scene_test.h"
#include "scene.h"

static double now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec / 1e6;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: %s BODY.json [runs] [render]\n", argv[0]);
        return 2;
    }
    FILE *f = fopen(argv[1], "rb");
    if (!f) {
        perror(argv[1]);
        return 2;
    }
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *body = malloc((size_t)n + 1);
    if (!body || fread(body, 1, (size_t)n, f) != (size_t)n) {
        fprintf(stderr, "cannot read %s\n", argv[1]);
        return 2;
    }
    fclose(f);
    int runs = argc > 2 ? atoi(argv[2]) : 7;
    if (runs < 1 || runs > 1000) runs = 7;
    enum scene_endpoint ep =
        argc > 3 && strcmp(argv[3], "render") == 0 ? SCENE_FOR_RENDER : SCENE_FOR_INTENSITIES;
    int general = argc > 3 && strcmp(argv[3], "general") == 0;
    struct limits lim = limits_default();
    lim.max_points = (size_t)1 << 32;
    double *t = malloc(sizeof *t * (size_t)runs);
    if (!t) return 2;
    size_t npoints = 0;
    for (int r = 0; r < runs; r++) {
        struct scene sc;
        struct problem pb;
        memset(&pb, 0, sizeof pb);
        double t0 = now_ms();
        int rc = general ? scene_parse_general(body, (size_t)n, ep, &lim, &sc, &pb)
                         : scene_parse(body, (size_t)n, ep, &lim, &sc, &pb);
        t[r] = now_ms() - t0;
        if (rc) {
            printf("problem %d %s: %s\n", pb.status, pb.pointer, pb.detail);
            return 1;
        }
        npoints = sc.npoints;
        scene_free(&sc);
    }
    qsort(t, (size_t)runs, sizeof *t, cmp);
    printf("%s: %ld bytes, %zu points, median %.1f ms (min %.1f, max %.1f, %d runs)\n",
           general ? "scene_parse_general" : "scene_parse", n, npoints, t[runs / 2], t[0],
           t[runs - 1], runs);
    free(t);
    free(body);
    return 0;
}
