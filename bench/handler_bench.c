/* handler_bench.c -- the in-process cost of one request: the daemon's handler
 * (parse, validate, shade, encode: handler_handle, exactly what a POST runs
 * below the socket) timed on one body, for the bench's HTTP-overhead ratio.
 *
 *   handler_bench BODY.json [--path /v1/render] [--runs N] [--threads N]
 *
 * Prints one JSON line: {"kind": "inproc", "p50_us": ..., "min_us": ...,
 * "runs": N, "status": 200, "bytes": ...}. The first runs warm the caches and
 * the allocator and are not counted. Not part of the product.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "service/handler.h"
#include "util/alloc.h"
#include "util/pool.h"

static double now_us(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e6 + (double)t.tv_nsec * 1e-3;
}

static int cmpd(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : (x > y ? 1 : 0);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: handler_bench BODY.json [--path P] [--runs N] [--threads N]\n");
        return 2;
    }
    const char *path = "/v1/render";
    int runs = 2000;
    unsigned threads = 1;
    for (int i = 2; i + 1 < argc; i += 2) {
        if (!strcmp(argv[i], "--path")) path = argv[i + 1];
        else if (!strcmp(argv[i], "--runs")) runs = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--threads")) threads = (unsigned)atoi(argv[i + 1]);
    }
    if (runs < 1) runs = 1;
    FILE *f = fopen(argv[1], "rb");
    if (!f) {
        perror(argv[1]);
        return 2;
    }
    static char body[1 << 20];
    size_t len = fread(body, 1, sizeof body, f);
    fclose(f);
    mem_keep_freed(); /* as phongd and phong do */
    struct handler_env env = handler_env_default();
    env.threads = threads;
    /* the daemon's pool: threads - 1 workers beside the caller */
    struct pool *pool = threads > 1 ? pool_create(threads - 1) : NULL;
    env.pool = pool;
    struct handler_request rq = {"POST", path, "application/json", body, len, NULL, NULL};
    double *t = malloc(sizeof *t * (size_t)runs);
    if (!t) return 2;
    int status = 0;
    size_t bytes = 0;
    for (int i = -runs / 10 - 1; i < runs; i++) {
        struct handler_response rs;
        double t0 = now_us();
        handler_handle(&env, &rq, &rs);
        double dt = now_us() - t0;
        status = rs.status;
        bytes = rs.body_len;
        handler_response_free(&rs);
        if (i >= 0) t[i] = dt;
    }
    qsort(t, (size_t)runs, sizeof *t, cmpd);
    printf("{\"kind\": \"inproc\", \"p50_us\": %.2f, \"min_us\": %.2f, \"runs\": %d, \"status\": %d, "
           "\"bytes\": %zu}\n",
           t[runs / 2], t[0], runs, status, bytes);
    free(t);
    pool_destroy(pool);
    return status == 200 ? 0 : 1;
}
