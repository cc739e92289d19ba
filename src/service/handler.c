/* handler.c -- routing, parse -> validate -> core -> encode, errors (see handler.h). */
#include "service/handler.h"

#include <stdatomic.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>
#include <time.h>

#include "util/alloc.h"
#include "output/pipeline.h"
#include "util/body.h"
#include "util/pool.h"
#include "service/cache.h"
#include "service/etag.h"
#include "service/metrics.h"
#include "service/query.h"
#include "output/exr.h"    /* EXROUT_REVISION, for the ETag */
#include "output/pngout.h" /* PNGOUT_REVISION, for the ETag */
#include "problem.h"
#include "scene.h"

/* The route table, one row per endpoint: everything the server knows about
 * an endpoint besides its handler below. Routing and the Allow header read
 * the paths and methods, /metrics its label (handler_endpoint_name), the
 * HTTP layer its weight (handler_endpoint_heavy). */
struct route {
    const char *const *paths; /* NULL-terminated; NULL: no path routes here (OTHER) */
    const char *name;         /* the metrics' `endpoint` label */
    bool api;                 /* the methods: API_ALLOW (POST, GET and HEAD with ?scene=,
                                 OPTIONS); else GET and HEAD */
    bool heavy;               /* real work (a render): bounded by --max-inflight */
};

#define API_ALLOW "GET, HEAD, POST, OPTIONS"
#define PATHS(...) ((const char *const[]){__VA_ARGS__, NULL})

static const struct route routes[HANDLER_EP_COUNT] = {
    [HANDLER_EP_RENDER] = {PATHS("/v1/render"), "render", true, true},
    [HANDLER_EP_INTENSITIES] = {PATHS("/v1/intensities"), "intensities", true, true},
    [HANDLER_EP_HEALTHZ] = {PATHS("/healthz"), "healthz", false, false},
    [HANDLER_EP_READYZ] = {PATHS("/readyz"), "readyz", false, false},
    [HANDLER_EP_METRICS] = {PATHS("/metrics"), "metrics", false, false},
    [HANDLER_EP_OPENAPI] = {PATHS("/v1/openapi.yaml"), "openapi", false, false},
    [HANDLER_EP_UI] = {PATHS("/", "/ui/app.js", "/ui/style.css", "/ui/icon.svg"), "ui", false, false},
    [HANDLER_EP_OTHER] = {NULL, "other", false, false},
};
_Static_assert(HANDLER_EP_COUNT <= METRICS_MAX_ENDPOINTS, "every endpoint has its metrics");

static const char PROBLEM_JSON[] = "application/problem+json";

/* The playground's files (ui/): the page loads only the daemon's own files,
 * talks only to the daemon, and shows the renders as data: (or blob:) URLs
 * that app.js makes from the daemon's answers. No inline script or style. */
static const char UI_CSP[] =
    "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' blob: data:; "
    "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'";

/* When even the 500 cannot be allocated. */
static const char OOM_BODY[] =
    "{\"type\":\"urn:phongd:problem:internal\",\"title\":\"Internal server error\","
    "\"status\":500,\"detail\":\"out of memory\",\"pointer\":\"\"}";

struct handler_env handler_env_default(void)
{
    struct handler_env e;
    memset(&e, 0, sizeof e);
    e.limits = limits_default();
    e.threads = 1;
    e.path = PHONG_PATH_AUTO;
    e.draining = false;
    return e;
}

const char *handler_endpoint_name(enum handler_endpoint ep)
{
    return routes[(unsigned)ep < HANDLER_EP_COUNT ? ep : HANDLER_EP_OTHER].name;
}

bool handler_endpoint_heavy(enum handler_endpoint ep)
{
    return (unsigned)ep < HANDLER_EP_COUNT && routes[ep].heavy;
}

/* The endpoint of a path (the part before any '?'), or HANDLER_EP_OTHER. */
static enum handler_endpoint find_route(const char *path)
{
    if (!path) return HANDLER_EP_OTHER;
    size_t n = strcspn(path, "?");
    for (int e = 0; e < HANDLER_EP_COUNT; e++)
        for (const char *const *p = routes[e].paths; p && *p; p++)
            if (strlen(*p) == n && !memcmp(*p, path, n)) return (enum handler_endpoint)e;
    return HANDLER_EP_OTHER;
}

enum handler_endpoint handler_route(const char *path)
{
    return find_route(path);
}

static void reset(struct handler_response *rs)
{
    memset(rs, 0, sizeof *rs);
    rs->content_type = "text/plain";
    rs->endpoint = HANDLER_EP_OTHER;
}

void handler_cors(const struct handler_env *env, const char *origin, struct handler_response *rs)
{
    const char *list = env ? env->cors_origins : NULL;
    rs->cors_origin[0] = '\0';
    rs->cors_vary = false;
    if (!list || !*list) return;
    rs->cors_vary = true;
    size_t olen = origin ? strlen(origin) : 0;
    for (const char *p = list; *p;) {
        size_t n = strcspn(p, ",");
        if (n == 1 && *p == '*') {
            snprintf(rs->cors_origin, sizeof rs->cors_origin, "*");
            return;
        }
        /* exact bytes: browsers send the origin serialised (lowercase scheme
         * and host, no default port), as the list is written */
        if (origin && n == olen && !memcmp(p, origin, n) && n < sizeof rs->cors_origin) {
            memcpy(rs->cors_origin, origin, n);
            rs->cors_origin[n] = '\0';
            return;
        }
        p += n;
        if (*p == ',') p++;
    }
}

void handler_response_free(struct handler_response *rs)
{
    if (!rs) return;
    if (!rs->body_static) mem_free(rs->body);
    rs->body = NULL;
    rs->body_len = 0;
    rs->body_static = false;
    pipeline_close(rs->stream);
    rs->stream = NULL;
    if (rs->stream_scene) {
        scene_free(rs->stream_scene);
        mem_free(rs->stream_scene);
        rs->stream_scene = NULL;
    }
}

static int set_static(struct handler_response *rs, int status, const char *type, const char *body,
                      size_t len)
{
    rs->status = status;
    rs->content_type = type;
    rs->body = (char *)(uintptr_t)body; /* static: never written, never freed */
    rs->body_len = len;
    rs->body_static = true;
    return status;
}

/* The problem as the response; a 503 also gets Retry-After. */
static int set_problem(struct handler_response *rs, const struct problem *pb)
{
    handler_response_free(rs);
    size_t len = 0;
    char *json = problem_to_json(pb, &len);
    rs->etag[0] = '\0'; /* an error is not the scene's answer */
    rs->cache_control = NULL;
    if (!json) return set_static(rs, 500, PROBLEM_JSON, OOM_BODY, sizeof OOM_BODY - 1);
    rs->status = pb->status;
    rs->content_type = PROBLEM_JSON;
    rs->body = json;
    rs->body_len = len;
    rs->body_static = false;
    if (pb->status == 503 && !rs->retry_after) rs->retry_after = 1;
    return pb->status;
}

int handler_error(struct handler_response *rs, int status, const char *detail)
{
    struct problem pb = {0};
    problem_set(&pb, status, "", "%s", detail ? detail : "");
    return set_problem(rs, &pb);
}

int handler_unauthorized(struct handler_response *rs, bool presented)
{
    struct problem pb = {0};
    problem_set(&pb, 401, "", "%s",
                presented ? "the Authorization: Bearer token is not one this server accepts"
                          : "this server needs an Authorization: Bearer token");
    set_problem(rs, &pb);
    /* RFC 6750 section 3: an error code only when a token was presented */
    snprintf(rs->www_authenticate, sizeof rs->www_authenticate, "Bearer realm=\"phongd\"%s",
             presented ? ", error=\"invalid_token\"" : "");
    return rs->status;
}

/* A path fit for a detail sentence: printable ASCII, at most 200 bytes. */
static void clean_path(const char *path, char *out, size_t size)
{
    size_t i = 0;
    for (; path && path[i] && i + 4 < size && i < 200; i++) {
        unsigned char c = (unsigned char)path[i];
        out[i] = c >= 0x20 && c < 0x7f ? (char)c : '?';
    }
    if (path && path[i]) {
        memcpy(out + i, "...", 3);
        i += 3;
    }
    out[i] = '\0';
}

/* "application/json", any case, optionally followed by parameters. */
static bool is_json_type(const char *ct)
{
    if (!ct) return false;
    while (*ct == ' ' || *ct == '\t') ct++;
    static const char want[] = "application/json";
    if (strncasecmp(ct, want, sizeof want - 1)) return false;
    ct += sizeof want - 1;
    while (*ct == ' ' || *ct == '\t') ct++;
    return *ct == '\0' || *ct == ';';
}

int handler_precheck(const struct handler_request *rq, struct handler_response *rs)
{
    reset(rs);
    enum handler_endpoint ep = find_route(rq->path);
    const struct route *r = &routes[ep];
    char path[256];
    if (ep == HANDLER_EP_OTHER) {
        clean_path(rq->path, path, sizeof path);
        struct problem pb = {0};
        problem_set(&pb, 404, "", "no such resource: %s", path);
        return set_problem(rs, &pb);
    }
    rs->endpoint = ep;
    const char *m = rq->method ? rq->method : "";
    bool ok = !strcmp(m, "GET") || !strcmp(m, "HEAD") ||
              (r->api && (!strcmp(m, "POST") || !strcmp(m, "OPTIONS")));
    if (!ok) {
        clean_path(rq->path, path, sizeof path);
        char meth[32];
        clean_path(m, meth, sizeof meth);
        struct problem pb = {0};
        problem_set(&pb, 405, "", "%s does not take %s; it takes %s", path, meth,
                    r->api ? API_ALLOW : "GET, HEAD");
        set_problem(rs, &pb);
        snprintf(rs->allow, sizeof rs->allow, "%s", r->api ? API_ALLOW : "GET, HEAD");
        rs->endpoint = ep;
        return rs->status;
    }
    if (r->api && !strcmp(m, "POST") && !is_json_type(rq->content_type)) {
        char ct[256];
        clean_path(rq->content_type ? rq->content_type : "(none)", ct, sizeof ct);
        struct problem pb = {0};
        problem_set(&pb, 415, "", "the body must be application/json, not %s", ct);
        set_problem(rs, &pb);
        rs->endpoint = ep;
        return rs->status;
    }
    return 0;
}

/* GET / and /ui/NAME: an embedded file of ui/ (mk/service.mk). */
static int serve_ui(const char *path, struct handler_response *rs)
{
    size_t n = strcspn(path, "?");
    if (n == 1) {
        path = "/ui/index.html";
        n = strlen(path);
    }
    for (size_t i = 0; i < handler_ui_files_count; i++) {
        const struct handler_ui_file *f = &handler_ui_files[i];
        if (strlen(f->path) == n && !memcmp(f->path, path, n)) {
            rs->csp = UI_CSP;
            return set_static(rs, 200, f->content_type, (const char *)f->data, f->len);
        }
    }
    return handler_error(rs, 404, "no such resource");
}

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

static int oom(struct handler_response *rs, const char *what)
{
    struct problem pb = {0};
    problem_set(&pb, 500, "", "out of memory while %s", what);
    return set_problem(rs, &pb);
}

static bool is_cancelled(const struct handler_env *env)
{
    return env->cancel && atomic_load(env->cancel);
}

/* The answer to an abandoned request: 503, a problem of its own type. */
static int abandoned(const struct handler_env *env, struct handler_response *rs)
{
    struct problem pb = {0};
    problem_set(&pb, 503, "",
                "the request was still being worked on at this server's deadline of %u s and was "
                "abandoned: ask for less work (a smaller image or region, fewer samples, lights or "
                "points), or retry when the server is less busy",
                env->deadline);
    pb.type = "urn:phongd:problem:deadline";
    pb.title = "Deadline exceeded";
    set_problem(rs, &pb);
    rs->retry_after = env->deadline ? env->deadline : 1;
    rs->cancelled = true;
    return rs->status;
}

static bool is_get(const struct handler_request *rq)
{
    return rq->method && (!strcmp(rq->method, "GET") || !strcmp(rq->method, "HEAD"));
}

/* A scene request up to the shading: the scene from the body (POST) or the
 * query (GET, HEAD), parsed; its ETag; If-None-Match; the cache. Returns 0
 * with *sc parsed and *key holding the cache key (key->len == 0: not
 * cacheable) when the work is to be done, or the status of the response it
 * filled (an error, 304, or 200 from the cache; *sc and *key hold nothing). */
static int scene_prologue(const struct handler_env *env, const struct handler_request *rq,
                          struct handler_response *rs, enum scene_endpoint sep, struct scene *sc,
                          struct body *key, double *t1)
{
    double t0 = now();
    struct problem pb = {0};
    memset(sc, 0, sizeof *sc);
    body_init(key, cache_max_entry(env->cache));
    const char *body = rq->body ? rq->body : "";
    size_t len = rq->body_len;
    char *decoded = NULL;
    bool get = is_get(rq);
    if (get) {
        if (query_scene(rq->query, env->limits.max_body, &decoded, &len, &pb) != 0)
            return set_problem(rs, &pb);
        body = decoded;
    }
    int r = sep == SCENE_FOR_RENDER
                ? scene_parse(body, len, sep, &env->limits, sc, &pb)
                : scene_parse_threads(body, len, sep, &env->limits,
                                      env->threads ? env->threads : 1, env->pool, sc, &pb);
    mem_free(decoded);
    if (r != 0) {
        if (!pb.status) problem_set(&pb, 500, "", "the scene could not be read");
        return set_problem(rs, &pb);
    }
    *t1 = now();
    /* the encoders' and the points arithmetic's revisions too: the same
     * scene and version from a build whose PNG, EXR or intensities bytes
     * differ must not share an ETag (an EXR's revision only in an EXR's
     * tag, the points' only in an intensities tag, so that a PNG's stays
     * what it was) */
    const char *rev = sep == SCENE_FOR_INTENSITIES
                          ? PHONGD_VERSION "+png" PNGOUT_REVISION "+points" PHONG_POINTS_REVISION
                      : sc->format == SCENE_FORMAT_EXR
                          ? PHONGD_VERSION "+png" PNGOUT_REVISION "+exr" EXROUT_REVISION
                          : PHONGD_VERSION "+png" PNGOUT_REVISION;
    bool keyed = etag_scene(sc, sep, rev, rs->etag, env->cache ? key : NULL);
    if (get) rs->cache_control = HANDLER_CACHE_CONTROL_GET;
    if (etag_none_match(rq->if_none_match, rs->etag)) {
        scene_free(sc);
        body_free(key);
        rs->status = 304;
        snprintf(rs->server_timing, sizeof rs->server_timing, "parse;dur=%.3f",
                 (*t1 - t0) * 1e3);
        return 304;
    }
    if (!env->cache) return 0;
    struct cache_hit hit;
    if (keyed && cache_get(env->cache, key->data, key->len, &hit) == 0) {
        scene_free(sc);
        body_free(key);
        metrics_cache_lookup(true);
        rs->status = 200;
        rs->content_type = hit.content_type;
        rs->body = hit.body;
        rs->body_len = hit.len;
        rs->body_static = false;
        snprintf(rs->server_timing, sizeof rs->server_timing,
                 "parse;dur=%.3f, cache;desc=\"hit\"", (now() - t0) * 1e3);
        return 200;
    }
    metrics_cache_lookup(false);
    if (!keyed) body_free(key);
    return 0;
}

/* Keeps a fresh 200 in the cache under key (when there is one), and frees key. */
static void scene_epilogue(const struct handler_env *env, struct handler_response *rs,
                           struct body *key)
{
    if (env->cache && key->len && rs->status == 200) {
        cache_put(env->cache, key->data, key->len, rs->content_type, rs->body, rs->body_len);
        struct cache_stats st;
        cache_stats(env->cache, &st);
        metrics_cache_bytes(st.bytes);
    }
    if (env->cache) {
        size_t n = strlen(rs->server_timing);
        snprintf(rs->server_timing + n, sizeof rs->server_timing - n, ", cache;desc=\"miss\"");
    }
    body_free(key);
}

/* The 200 of a render or intensities request: the body (taken), its
 * Server-Timing from the stage times t (start, parsed, shaded, encoded),
 * then the cache (scene_epilogue). Returns 200. */
static int answer_200(const struct handler_env *env, struct handler_response *rs, struct body *key,
                      const char *type, char *body, size_t len, uint64_t pixels, enum phong_path path,
                      const double t[4])
{
    rs->status = 200;
    rs->content_type = type;
    rs->body = body;
    rs->body_len = len;
    rs->body_static = false;
    rs->pixels_shaded = pixels;
    snprintf(rs->server_timing, sizeof rs->server_timing,
             "parse;dur=%.3f, shade;dur=%.3f, encode;dur=%.3f, path;desc=\"%s\"",
             (t[1] - t[0]) * 1e3, (t[2] - t[1]) * 1e3, (t[3] - t[2]) * 1e3, phong_path_name(path));
    scene_epilogue(env, rs, key);
    return 200;
}

/* The pipeline's job for a parsed scene: on the request's threads and pool,
 * stopping when env->cancel is set. */
static struct pipeline_job scene_job(const struct handler_env *env, const struct scene *sc,
                                     enum pipeline_format format)
{
    struct pipeline_job job = pipeline_job_default();
    job.format = format;
    job.scene = &sc->core;
    job.path = env->path;
    job.points = (const double(*)[3])sc->points;
    job.npoints = sc->npoints;
    job.terms = sc->terms;
    job.threads = env->threads ? env->threads : 1;
    job.pool = env->pool;
    job.cancel = env->cancel;
    job.keep_bytes = env->stream_keep;
    return job;
}

/* The answer to a pipeline's result: the 200 (answer_200: the body taken,
 * the stage times from the pipeline's), or the problem of its failure
 * (what: the step named in an out-of-memory 500). */
static int answer(const struct handler_env *env, struct handler_response *rs, struct body *key,
                  const char *type, enum pipeline_result r, char *body, size_t len,
                  const struct pipeline_stats *ps, const double t01[2], const char *what)
{
    if (r == PIPELINE_DONE && is_cancelled(env)) {
        mem_free(body);
        r = PIPELINE_CANCELLED;
    }
    if (r != PIPELINE_DONE) {
        body_free(key);
        struct problem pb = {0};
        switch (r) {
        case PIPELINE_CANCELLED: return abandoned(env, rs);
        case PIPELINE_NO_EXR_LIBRARY:
            problem_set(&pb, 500, "/image/format", "%s", pipeline_result_detail(r));
            return set_problem(rs, &pb);
        default: return oom(rs, what);
        }
    }
    /* shade: the time this thread spent making rows or points; encode: the rest */
    double t3 = now();
    double t[4] = {t01[0], t01[1], t01[1] + ps->shade_seconds, t3};
    if (t[2] > t3) t[2] = t3;
    return answer_200(env, rs, key, type, body, len, ps->pixels_shaded, ps->path, t);
}

int handler_stream_failed(const struct handler_env *env, struct handler_response *rs,
                          enum pipeline_result r)
{
    static const char *const what[] = {"encoding the PNG", "rendering or encoding the EXR",
                                       "writing the intensities"};
    const char *type = rs->content_type ? rs->content_type : "";
    int f = !strcmp(type, "image/png") ? 0 : !strcmp(type, "image/x-exr") ? 1 : 2;
    struct body none;
    body_init(&none, 0);
    struct pipeline_stats ps = {PHONG_PATH_DOUBLE, 0, 0, 0};
    double t01[2] = {0, 0};
    if (r == PIPELINE_DONE || r == PIPELINE_BLOCK) r = PIPELINE_CANCELLED;
    handler_response_free(rs);
    return answer(env, rs, &none, "", r, NULL, 0, &ps, t01, what[f]);
}

/* env->stream: the 200 with its pipeline opened on the scene (moved into
 * the response), the body left to the caller (handler.h, STREAMING). A PNG
 * or EXR is compressed first (pipeline_prepare, under the flag): one that
 * fits env->stream_keep is answered whole, as without env->stream (cached,
 * its length known); a larger one is streamed, each block made again. */
static int open_stream(const struct handler_env *env, struct handler_response *rs, struct scene *sc,
                       struct body *key, enum pipeline_format f, const double t01[2],
                       const char *type, const char *what)
{
    struct scene *kept = mem_alloc(sizeof *kept);
    if (!kept) {
        body_free(key);
        scene_free(sc);
        return oom(rs, "keeping the scene for its stream");
    }
    *kept = *sc;
    struct pipeline_job job = scene_job(env, kept, f);
    struct pipeline *p = NULL;
    if (pipeline_open(&job, &p) != PIPELINE_DONE) {
        body_free(key);
        scene_free(kept);
        mem_free(kept);
        return oom(rs, "opening the answer's pipeline");
    }
    if (f != PIPELINE_INTENSITIES) {
        enum pipeline_result r = pipeline_prepare(p);
        char *body = NULL;
        size_t len = 0;
        if (r != PIPELINE_DONE || pipeline_take(p, &body, &len)) {
            struct pipeline_stats ps;
            pipeline_stats(p, &ps);
            pipeline_close(p);
            scene_free(kept);
            mem_free(kept);
            return answer(env, rs, key, type, r, body, len, &ps, t01, what);
        }
    }
    body_free(key); /* a streamed answer is not cached */
    rs->status = 200;
    rs->content_type = pipeline_content_type(p);
    rs->stream = p;
    rs->stream_scene = kept;
    snprintf(rs->server_timing, sizeof rs->server_timing, "parse;dur=%.3f", (t01[1] - t01[0]) * 1e3);
    return 200;
}

/* parse -> pipeline -> answer, for a render or intensities request. */
static int do_scene(const struct handler_env *env, const struct handler_request *rq,
                    struct handler_response *rs, enum scene_endpoint sep)
{
    double t01[2] = {now(), 0};
    t01[1] = t01[0];
    struct scene sc;
    struct body key;
    int st = scene_prologue(env, rq, rs, sep, &sc, &key, &t01[1]);
    if (st) return st;
    enum pipeline_format f = sep == SCENE_FOR_INTENSITIES    ? PIPELINE_INTENSITIES
                             : sc.format == SCENE_FORMAT_EXR ? PIPELINE_EXR
                                                             : PIPELINE_PNG;
    static const char *const what[] = {"encoding the PNG", "rendering or encoding the EXR",
                                       "writing the intensities"};
    static const char *const type[] = {"image/png", "image/x-exr", "application/json"};
    if (env->stream) return open_stream(env, rs, &sc, &key, f, t01, type[f], what[f]);
    struct pipeline_job job = scene_job(env, &sc, f);
    char *body = NULL;
    size_t len = 0;
    struct pipeline_stats ps;
    enum pipeline_result r = pipeline_run(&job, &body, &len, &ps);
    scene_free(&sc);
    return answer(env, rs, &key, type[f], r, body, len, &ps, t01, what[f]);
}

int handler_handle(const struct handler_env *env, const struct handler_request *rq,
                   struct handler_response *rs)
{
    if (handler_precheck(rq, rs)) return rs->status;
    enum handler_endpoint ep = handler_route(rq->path);
    rs->endpoint = ep;
    int st;
    if (rq->method && !strcmp(rq->method, "OPTIONS")) {
        /* precheck let it through: an API endpoint. A CORS preflight when
         * handler_cors() allows the origin; the Allow list either way. */
        st = set_static(rs, 204, "text/plain", "", 0);
        snprintf(rs->allow, sizeof rs->allow, "%s", API_ALLOW);
        rs->preflight = true;
        return st;
    }
    switch (ep) {
    case HANDLER_EP_RENDER:
        st = do_scene(env, rq, rs, SCENE_FOR_RENDER);
        break;
    case HANDLER_EP_INTENSITIES:
        st = do_scene(env, rq, rs, SCENE_FOR_INTENSITIES);
        break;
    case HANDLER_EP_HEALTHZ:
        st = set_static(rs, 200, "text/plain; charset=utf-8", "ok\n", 3);
        break;
    case HANDLER_EP_READYZ:
        if (env->draining) {
            st = handler_error(rs, 503, "draining: the server is shutting down");
        } else {
            st = set_static(rs, 200, "text/plain; charset=utf-8", "ready\n", 6);
        }
        break;
    case HANDLER_EP_METRICS: {
        const char *labels[HANDLER_EP_COUNT];
        for (int e = 0; e < HANDLER_EP_COUNT; e++) labels[e] = routes[e].name;
        size_t len = 0;
        char *text = metrics_render(PHONGD_VERSION, labels, HANDLER_EP_COUNT, &len);
        if (!text) {
            st = oom(rs, "writing the metrics");
            break;
        }
        rs->status = st = 200;
        rs->content_type = "text/plain; version=0.0.4; charset=utf-8";
        rs->body = text;
        rs->body_len = len;
        break;
    }
    case HANDLER_EP_OPENAPI:
        st = set_static(rs, 200, "application/yaml", (const char *)phongd_openapi_yaml,
                        phongd_openapi_yaml_len);
        break;
    case HANDLER_EP_UI:
        st = serve_ui(rq->path, rs);
        break;
    default:
        st = handler_error(rs, 404, "no such resource");
        break;
    }
    rs->endpoint = ep;
    return st;
}
