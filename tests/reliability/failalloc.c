/* failalloc.c -- every request path under allocation failure, in process.
 *
 * For each request of a fixed list (renders 8/16 bit, alpha, sRGB, region,
 * intensities with and without terms, every error class, the GET endpoints),
 * and for n = 0, 1, 2, ... : make the allocation after n succeed fail
 * (mem_fail_after), handle the request, and check the answer is the same
 * status as without a failure or a clean 500 problem (valid problem+json,
 * "status": 500), never a crash. The sweep of one request ends at the first n
 * whose failure was never reached (the request needed fewer allocations).
 * Leaks are what the sanitizer build (make sanitize) or valgrind (failalloc.sh
 * runs this under memcheck in the plain build) report at exit.
 *
 * Prints "# failalloc: <requests> requests, <runs> runs, <n500> answered 500"
 * and the testhelp RESULT line.
 */
#include <cjson/cJSON.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "util/alloc.h"
#include "service/handler.h"
#include "../testhelp.h"

struct rq {
    const char *method, *path, *ctype, *body;
};

static const struct rq requests[] = {
    /* contract 1.1: the scene in the URL (base64url of the JSON) */
    {"GET", "/v1/render?scene=eyJzcGhlcmUiOiB7fSwgImltYWdlIjogeyJ3aWR0aCI6IDEyLCAiaGVpZ2h0IjogOCwgImFscGhhIjogdHJ1ZX19", NULL, NULL},
    {"GET", "/v1/intensities?scene=eyJzcGhlcmUiOiB7fSwgInBvaW50cyI6IFtbMCwgMCwgMV0sIFsxLCAwLCAwXV0sICJ0ZXJtcyI6IHRydWV9", NULL, NULL},
    {"POST", "/v1/render", "application/json", "{\"sphere\": {}, \"image\": {\"width\": 16, \"height\": 12}}"},
    {"POST", "/v1/render", "application/json",
     "{\"sphere\": {\"radius\": 2}, \"material\": {\"specular\": [1, 1, 1], \"shininess\": 30},"
     " \"lights\": [{\"type\": \"ambient\", \"color\": [0.1, 0.1, 0.1]},"
     " {\"type\": \"point\", \"position\": [4, 4, 6]}, {\"type\": \"spot\", \"position\": [0, 5, 5],"
     " \"direction\": [0, -1, -1], \"cutoff\": 30}],"
     " \"image\": {\"width\": 20, \"height\": 30, \"bit_depth\": 16, \"alpha\": true,"
     " \"encoding\": \"srgb\", \"samples\": 2, \"region\": [2, 3, 10, 20]}}"},
    {"POST", "/v1/render", "application/json; charset=utf-8",
     "{\"sphere\": {}, \"camera\": {\"projection\": \"orthographic\"}, \"image\": {\"width\": 9, \"height\": 1}}"},
    {"POST", "/v1/intensities", "application/json",
     "{\"sphere\": {}, \"points\": [[0, 0, 1], [0.6, 0.8, 0], [1, 1, 1]]}"},
    {"POST", "/v1/intensities", "application/json",
     "{\"sphere\": {}, \"terms\": true, \"material\": {\"specular\": [1, 1, 1], \"shininess\": 1e6},"
     " \"points\": [[0, 0, 1], [0, 1e-9, 1]]}"},
    /* image.format "exr" (1.1): bands of doubles, the half image, OpenEXRCore */
    {"POST", "/v1/render", "application/json",
     "{\"sphere\": {}, \"image\": {\"width\": 20, \"height\": 70, \"format\": \"exr\"}}"},
    {"POST", "/v1/render", "application/json",
     "{\"sphere\": {}, \"image\": {\"width\": 12, \"height\": 9, \"format\": \"exr\", \"bit_depth\": 32,"
     " \"alpha\": true, \"term\": \"diffuse\", \"region\": [1, 2, 8, 5]}}"},
    {"POST", "/v1/render", "application/json", "{\"sphere\": {"},                    /* 400 */
    {"POST", "/v1/render", "application/json", "{\"sphere\": {}, \"sphere\": {}}"},  /* 400 dup */
    {"POST", "/v1/render", "application/json", "{\"sphere\": {\"positon\": 1}}"},   /* 422 */
    {"POST", "/v1/render", "application/json",
     "{\"sphere\": {}, \"lights\": [{\"type\": \"spot\", \"cutoff\": 91}]}"},         /* 422 */
    {"POST", "/v1/render", "application/json",
     "{\"sphere\": {}, \"image\": {\"width\": 100000, \"height\": 100000}}"},         /* 422 pixels */
    {"POST", "/v1/intensities", "application/json", "{\"sphere\": {}}"},              /* 422 */
    {"POST", "/v1/render", "text/plain", "{\"sphere\": {}}"},                         /* 415 */
    {"GET", "/v1/render", NULL, NULL},                                 /* 400: no ?scene= */
    {"GET", "/nowhere", NULL, NULL},                                                  /* 404 */
    {"GET", "/healthz", NULL, NULL},
    {"GET", "/readyz", NULL, NULL},
    {"GET", "/metrics", NULL, NULL},
    {"GET", "/v1/openapi.yaml", NULL, NULL},
    {"HEAD", "/healthz", NULL, NULL},
};

static int problem_ok(const struct handler_response *rs)
{
    if (strcmp(rs->content_type, "application/problem+json") != 0) return 0;
    cJSON *j = cJSON_ParseWithLength(rs->body, rs->body_len);
    if (!j) return 0;
    cJSON *s = cJSON_GetObjectItemCaseSensitive(j, "status");
    int ok = cJSON_IsNumber(s) && s->valuedouble == rs->status;
    cJSON_Delete(j);
    return ok;
}

/* Whether the injected failure is still pending, i.e. was never reached.
 * Consumes it either way. */
static int failure_pending(long n)
{
    int pending = 0;
    for (long i = 0; i <= n + 1; i++) {
        void *p = mem_alloc(1);
        if (!p) {
            pending = 1;
            break;
        }
        mem_free(p);
    }
    mem_fail_after(-1);
    return pending;
}

int main(void)
{
    struct handler_env env = handler_env_default();
    env.limits.max_pixels = 64 * 64;
    env.threads = 2;
    unsigned long runs = 0, n500 = 0;
    size_t nreq = sizeof requests / sizeof requests[0];
    for (size_t k = 0; k < nreq; k++) {
        const struct rq *r = &requests[k];
        const char *query = strchr(r->path, '?');
        struct handler_request rq = {r->method, r->path, r->ctype, r->body,
                                     r->body ? strlen(r->body) : 0, query ? query + 1 : NULL,
                                     NULL};
        struct handler_response rs;
        memset(&rs, 0, sizeof rs);
        int plain = handler_handle(&env, &rq, &rs);
        size_t plain_len = rs.body_len;
        checkf(plain != 500, "%s %s: no 500 without a failure (got %d)", r->method, r->path, plain);
        handler_response_free(&rs);
        long n;
        for (n = 0; n < 100000; n++) {
            memset(&rs, 0, sizeof rs);
            mem_fail_after(n);
            int st = handler_handle(&env, &rq, &rs);
            int pending = failure_pending(n);
            runs++;
            if (st == 500) n500++;
            int ok = st == rs.status && (st == plain || (st == 500 && problem_ok(&rs)));
            if (ok && st == plain && plain != 200 && plain < 500) ok = problem_ok(&rs) || plain < 400;
            if (!ok || (pending && st != plain))
                checkf(0, "%s %s (request %zu), allocation %ld fails: status %d, expected %d or a 500 problem",
                       r->method, r->path, k, n, st, plain);
            if (pending) {
                checkf(st == plain && rs.body_len == plain_len,
                       "request %zu: the same answer when the failure is never reached", k);
                handler_response_free(&rs);
                break;
            }
            handler_response_free(&rs);
        }
        checkf(n < 100000, "request %zu: the sweep ended (%ld allocations)", k, n);
        printf("# failalloc: %s %s (request %zu): %ld allocations swept\n", r->method, r->path, k, n);
    }
    printf("# failalloc: %zu requests, %lu runs, %lu answered 500\n", nreq, runs, n500);
    return test_report("failalloc");
}
