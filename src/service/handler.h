/* handler.h -- one HTTP request in, one response out, below the socket.
 *
 * The whole of phongd's request handling that does not need a socket:
 * routing, 404 / 405 (with Allow) / 415, parse -> validate -> core -> encode,
 * and every error as application/problem+json. It knows nothing of
 * libmicrohttpd: http.c feeds it the request line, the Content-Type and the
 * body it accumulated, and sends back what it returns; the one-shot commands
 * (`phongd render`, `phongd intensities`) call it the same way; the fuzzer
 * drives it directly.
 *
 * USAGE
 *
 *   struct handler_env env = handler_env_default();   // limits, threads, ...
 *   struct handler_request rq = {"POST", "/v1/render", "application/json", body, len};
 *   struct handler_response rs;
 *   handler_handle(&env, &rq, &rs);          // never fails: rs is always filled
 *   send(rs.status, rs.content_type, rs.allow, rs.retry_after, rs.server_timing,
 *        rs.body, rs.body_len);
 *   handler_response_free(&rs);
 *
 * Threads: handler_handle() is reentrant; any number may run at once. It reads
 * the metrics counters (for GET /metrics) and records only the response
 * cache's hits, misses and size in them: the caller counts the request once
 * it knows the final status (http.c also answers some requests itself: 413,
 * 414, 503).
 *
 * Caching: a 200 from render or intensities carries an ETag (service/etag.h);
 * a request whose If-None-Match matches it gets 304 with no body, before any
 * shading. With env->cache, answers are kept by their normalized scene and a
 * repeated scene is answered from there (Server-Timing: cache;desc="hit").
 *
 * Memory: all allocation goes through alloc.h. Out of memory anywhere gives a
 * 500 problem (or, if even that cannot be allocated, a fixed static 500 body);
 * nothing leaks either way.
 */
#ifndef PHONGD_HANDLER_H
#define PHONGD_HANDLER_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "service/config.h"
#include "output/pipeline.h"
#include "phong.h"
#include "util/pool.h"

struct cache;
struct pipeline; /* output/pipeline.h */
struct scene;    /* scene.h */

/* The version /metrics, --version and the ready line report. */
#ifndef PHONGD_VERSION
#define PHONGD_VERSION "1.2.0"
#endif

/* api/openapi.yaml, embedded at build time (mk/service.mk generates it). */
extern const unsigned char phongd_openapi_yaml[];
extern const size_t phongd_openapi_yaml_len;

/* The playground's files (ui/), embedded at build time (mk/service.mk generates
 * them): GET / serves /ui/index.html, GET /ui/NAME the file ui/NAME. */
struct handler_ui_file {
    const char *path;         /* "/ui/app.js" */
    const char *content_type; /* "text/javascript; charset=utf-8" */
    const unsigned char *data;
    size_t len;
};
extern const struct handler_ui_file handler_ui_files[];
extern const size_t handler_ui_files_count;

/* The endpoints, for routing and for the metrics' `endpoint` label; each has
 * one row in handler.c's route table (paths, methods, label, weight). */
enum handler_endpoint {
    HANDLER_EP_RENDER,      /* POST, GET, HEAD, OPTIONS /v1/render */
    HANDLER_EP_INTENSITIES, /* POST, GET, HEAD, OPTIONS /v1/intensities */
    HANDLER_EP_HEALTHZ,     /* GET /healthz */
    HANDLER_EP_READYZ,      /* GET /readyz */
    HANDLER_EP_METRICS,     /* GET /metrics */
    HANDLER_EP_OPENAPI,     /* GET /v1/openapi.yaml */
    HANDLER_EP_UI,          /* GET / and /ui/...: the playground */
    HANDLER_EP_OTHER,       /* no such path: 404 */
    HANDLER_EP_COUNT
};

/* What the handler needs to know about the server it runs in. */
struct handler_env {
    struct limits limits;    /* body, pixels, points, lights */
    unsigned threads;        /* threads one render may use, the caller's included (>= 1) */
    struct pool *pool;       /* the workers they come from (util/pool.h); NULL: an
                                answer large enough for a split to pay starts a pool
                                of its own (output/pipeline.h) */
    enum phong_path path;    /* PHONG_PATH_AUTO, or a forced path (benchmarks) */
    bool draining;           /* true after SIGTERM: /readyz answers 503 */
    struct cache *cache;     /* the response cache (service/cache.h), NULL = none */
    const char *cors_origins; /* config.h's cors_origins: comma-separated, "*", NULL or "" = off */
    const atomic_int *cancel; /* NULL, or a flag another thread sets to abandon the
                                 request (the deadline, a client gone): see below */
    unsigned deadline;       /* seconds, for the detail of the deadline's 503 */
    bool stream;             /* a render or intensities 200 that is not a cache hit may be
                                left to the caller to produce block by block: resp->stream
                                (see STREAMING below) instead of resp->body */
    size_t stream_keep;      /* a streamed intensities answer keeps its numbers (shading
                                each point once) while they take at most this many bytes;
                                past it each block shades its points again (pipeline.h's
                                keep_bytes). A PNG or EXR whose compressed file fits it is
                                answered whole (resp->body, cached); a larger one is
                                streamed, each block rendered and compressed again */
};

/* One request. Nothing is owned; the strings are NUL-terminated, body need
 * not be (body_len bytes; body may be NULL when body_len is 0). */
struct handler_request {
    const char *method;       /* "GET", "HEAD", "POST", ... (case-sensitive, as HTTP says) */
    const char *path;         /* "/v1/render"; anything from '?' on is ignored */
    const char *content_type; /* the Content-Type header's value, NULL if absent */
    const char *body;
    size_t body_len;
    const char *query;         /* the raw query string after '?', without it; NULL if none
                                * (GET and HEAD of /v1/render and /v1/intensities read
                                * `scene` from it, see service/query.h) */
    const char *if_none_match; /* the If-None-Match header's value, NULL if absent */
};

/* One response. Header fields that are "" (or 0) are not sent. */
struct handler_response {
    int status;                /* HTTP status */
    const char *content_type;  /* static storage, never NULL */
    char allow[32];            /* the Allow header (405s): "POST" or "GET, HEAD" */
    unsigned retry_after;      /* seconds for Retry-After (every 503), 0 = none */
    char server_timing[256];   /* the Server-Timing header (renders, intensities) */
    const char *csp;           /* Content-Security-Policy (the playground), static; NULL = none */
    char *body;                /* body_len bytes; owned unless body_static */
    size_t body_len;
    bool body_static;          /* body is static storage: do not free it */
    enum handler_endpoint endpoint; /* for metrics and the access log */
    uint64_t pixels_shaded;    /* for phongd_pixels_shaded_total */
    char etag[40];             /* the ETag of a 200 or 304 from render / intensities, "" = none */
    const char *cache_control; /* Cache-Control (static storage), NULL = none */
    bool preflight;            /* a 204 to OPTIONS: CORS preflight headers, if allowed */
    /* CORS, filled by handler_cors(): */
    char cors_origin[256];     /* Access-Control-Allow-Origin, "" = none */
    bool cors_vary;            /* send Vary: Origin (CORS is on) */
    bool cancelled;            /* env->cancel was set: the 503 deadline problem, nothing else */
    char www_authenticate[64]; /* the WWW-Authenticate header (401s) */
    /* STREAMING (env->stream): a 200 whose body is still to be made.
     * stream is a pipeline (output/pipeline.h) opened on the parsed scene,
     * which this response keeps alive: the caller pulls the body with
     * pipeline_next (on a compute thread: that is where the work is done),
     * sends each block, and then frees the response, which closes the
     * pipeline. body is NULL and body_len 0; content_type is the
     * pipeline's; server_timing has the parse stage only; pixels_shaded
     * and the other stages are pipeline_stats' once the body is done. A
     * failure of pipeline_next (the flag set, no memory) after blocks were
     * sent means the response is truncated and must be aborted. Such an
     * answer is not put into the cache. A PNG's or EXR's stream has been
     * compressed once already: its length is known (pipeline_length), for
     * a Content-Length. NULL for every other response. */
    struct pipeline *stream;
    struct scene *stream_scene; /* what stream reads; freed with the response */
};

/* What a CORS answer carries besides Access-Control-Allow-Origin: a preflight
 * gets -Allow-Methods (the Allow header's list), -Allow-Headers and -Max-Age,
 * every other answer -Expose-Headers. */
#define HANDLER_CORS_ALLOW_HEADERS "Content-Type, Authorization, If-None-Match"
#define HANDLER_CORS_EXPOSE_HEADERS "ETag, Server-Timing"
#define HANDLER_CORS_MAX_AGE "86400"

/* Cache-Control of a GET's (or HEAD's) 200 and 304 from render / intensities:
 * the answer never changes for a given URL and server version, and the ETag
 * (which includes the version) makes revalidation after the day cheap. */
#define HANDLER_CACHE_CONTROL_GET "public, max-age=86400"


/* The defaults: limits_default(), 1 thread, PHONG_PATH_AUTO, not draining. */
struct handler_env handler_env_default(void);

/* The endpoint a path names (HANDLER_EP_OTHER if none); ignores a query string. */
enum handler_endpoint handler_route(const char *path);

/* The label of an endpoint in /metrics: "render", "intensities", "healthz",
 * "readyz", "metrics", "openapi", "ui", "other" (also for an out-of-range ep). */
const char *handler_endpoint_name(enum handler_endpoint ep);

/* Whether an endpoint does real work (renders, intensities): the requests
 * --max-inflight bounds. False for an out-of-range ep. */
bool handler_endpoint_heavy(enum handler_endpoint ep);

/* What can be decided from the request line and headers alone, before any
 * body is read: 404 for an unknown path, 405 (with Allow) for a method the
 * path does not take, 415 for a POST whose Content-Type is not
 * application/json (parameters allowed, case-insensitive). Returns 0 when the
 * request may go on (resp untouched), or the status, with resp filled (free it
 * with handler_response_free). req->body is not looked at. */
int handler_precheck(const struct handler_request *req, struct handler_response *resp);

/* Handles a complete request: handler_precheck(), then the endpoint. Always
 * fills *resp (status 200 or an error) and returns resp->status. When
 * env->cancel is set while a render or intensities request is worked on
 * (the core stops within milliseconds), or is found set when it is done,
 * the answer is 503 with Retry-After and a problem of type
 * urn:phongd:problem:deadline, resp->cancelled is true, and nothing of the
 * image or the numbers is in it. HEAD is
 * answered like GET, body included: the HTTP layer sends the headers only,
 * with the GET's Content-Length. */
int handler_handle(const struct handler_env *env, const struct handler_request *req,
                   struct handler_response *resp);

/* Fills resp with an application/problem+json error of this status (413,
 * 503 with retry_after, 500 ...) and detail, pointer "". For the HTTP layer's
 * own refusals, so that every error has the same shape. Returns status. */
int handler_error(struct handler_response *resp, int status, const char *detail);

/* Fills resp's CORS fields for a request from origin (the Origin header's
 * value, NULL if absent) under env->cors_origins: nothing when CORS is off;
 * otherwise cors_vary, and cors_origin when the origin is allowed ("*" when
 * any is). For every response, the HTTP layer's own refusals included. */
void handler_cors(const struct handler_env *env, const char *origin,
                  struct handler_response *resp);
/* Fills resp with the 401 problem for a request without a valid
 * `Authorization: Bearer` token (presented: one was sent, but it is not
 * valid), with its WWW-Authenticate challenge. Returns 401. */
int handler_unauthorized(struct handler_response *resp, bool presented);

/* A stream (resp->stream) whose pipeline_next failed with r before any of
 * its bytes were sent (a deadline that passed while its first blocks were
 * made, no memory): closes it and fills resp with the problem the whole
 * answer would have had (the deadline's 503 when cancelled, 500 otherwise).
 * r PIPELINE_DONE or PIPELINE_BLOCK counts as cancelled (the caller saw
 * env->cancel set). Returns the status. */
int handler_stream_failed(const struct handler_env *env, struct handler_response *resp,
                          enum pipeline_result r);

/* Frees the body (unless static), closes a stream and frees its scene,
 * and resets them; safe on a zeroed struct and twice. */
void handler_response_free(struct handler_response *resp);

#endif
