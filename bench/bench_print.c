/* bench_print.c -- how much faster the /v1/intensities printer is than the
 * obvious way (snprintf %.15g, %.16g, %.17g, each read back with strtod until
 * one round-trips), on the values a shaded point gives most: doubles in [0, 1).
 * Driven by bench/run.py (make bench); prints one JSON object on stdout:
 *
 *   bench_print [--n N] [--runs R]
 *
 * n points (3 n doubles) through intensities_to_json (one thread), median of R
 * runs; the snprintf + strtod loop over the same 3 n doubles, median of R runs;
 * the ratio of the two. This used to be an assertion in test_intensities.c,
 * where a wall-clock ratio on a shared machine (or under ASan) is noise; here
 * it is a measured figure, reported against its target, never a test.
 * Not part of the product.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "output/intensities.h"
#include "util/alloc.h"

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static int cmpd(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : (x > y ? 1 : 0);
}

static const char *opt(int argc, char **argv, const char *name, const char *def)
{
    for (int i = 1; i + 1 < argc; i++)
        if (!strcmp(argv[i], name)) return argv[i + 1];
    return def;
}

int main(int argc, char **argv)
{
    size_t n = (size_t)atol(opt(argc, argv, "--n", "1000000"));
    int runs = atoi(opt(argc, argv, "--runs", "5"));
    if (n < 1 || runs < 1) return 2;
    double(*pts)[3] = malloc(n * sizeof *pts);
    double *tf = malloc((size_t)runs * sizeof *tf), *ts = malloc((size_t)runs * sizeof *ts);
    if (!pts || !tf || !ts) return 1;
    uint64_t rng = 0x9e3779b97f4a7c15ull;
    for (size_t i = 0; i < n; i++)
        for (int c = 0; c < 3; c++) {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            pts[i][c] = (double)(rng >> 11) * 0x1p-53;
        }
    size_t bytes = 0;
    unsigned long sink = 0;
    for (int r = 0; r < runs; r++) {
        size_t len;
        double t0 = now();
        char *j = intensities_to_json((const double(*)[3])pts, n, NULL, &len);
        tf[r] = now() - t0;
        if (!j) return 1;
        bytes = len;
        mem_free(j);
        char tmp[40];
        t0 = now();
        for (size_t i = 0; i < n; i++)
            for (int c = 0; c < 3; c++)
                for (int prec = 15; prec <= 17; prec++) {
                    int k = snprintf(tmp, sizeof tmp, "%.*g", prec, pts[i][c]);
                    if (strtod(tmp, NULL) == pts[i][c]) {
                        sink += (unsigned long)k;
                        break;
                    }
                }
        ts[r] = now() - t0;
    }
    qsort(tf, (size_t)runs, sizeof *tf, cmpd);
    qsort(ts, (size_t)runs, sizeof *ts, cmpd);
    double fast = tf[runs / 2], slow = ts[runs / 2];
    printf("{\"kind\": \"print\", \"n\": %zu, \"doubles\": %zu, \"runs\": %d, \"bytes\": %zu, "
           "\"fast_ms\": %.3f, \"slow_ms\": %.3f, \"ns_per_double\": %.2f, \"ratio\": %.3f, "
           "\"sink\": %lu}\n",
           n, 3 * n, runs, bytes, fast * 1e3, slow * 1e3, fast / (3.0 * (double)n) * 1e9,
           fast > 0 ? slow / fast : 0.0, sink);
    free(pts);
    free(tf);
    free(ts);
    return 0;
}
