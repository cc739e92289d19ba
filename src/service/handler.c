/* handler.c -- routing, parse -> validate -> core -> encode, errors (see handler.h). */
#include "service/handler.h"

#include <stdio.h>
#include <string.h>
#include <strings.h>
#include <time.h>

#include "util/alloc.h"
#include "output/intensities.h"
#include "service/metrics.h"
#include "output/pngout.h"
#include "problem.h"
#include "scene.h"

/* The routing table: path, endpoint, the methods it takes (its Allow header). */
struct route {
    const char *path;
    enum handler_endpoint ep;
    bool post; /* POST only; else GET and HEAD */
};

static const struct route routes[] = {
    {"/v1/render", HANDLER_EP_RENDER, true},
    {"/v1/intensities", HANDLER_EP_INTENSITIES, true},
    {"/healthz", HANDLER_EP_HEALTHZ, false},
    {"/readyz", HANDLER_EP_READYZ, false},
    {"/metrics", HANDLER_EP_METRICS, false},
    {"/v1/openapi.yaml", HANDLER_EP_OPENAPI, false},
};

static const char *const ep_names[HANDLER_EP_COUNT] = {
    "render", "intensities", "healthz", "readyz", "metrics", "openapi", "other"};

static const char PROBLEM_JSON[] = "application/problem+json";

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
    return (unsigned)ep < HANDLER_EP_COUNT ? ep_names[ep] : "other";
}

static const struct route *find_route(const char *path)
{
    if (!path) return NULL;
    size_t n = strcspn(path, "?");
    for (size_t i = 0; i < sizeof routes / sizeof routes[0]; i++)
        if (strlen(routes[i].path) == n && !memcmp(routes[i].path, path, n)) return &routes[i];
    return NULL;
}

enum handler_endpoint handler_route(const char *path)
{
    const struct route *r = find_route(path);
    return r ? r->ep : HANDLER_EP_OTHER;
}

static void reset(struct handler_response *rs)
{
    memset(rs, 0, sizeof *rs);
    rs->content_type = "text/plain";
    rs->endpoint = HANDLER_EP_OTHER;
}

void handler_response_free(struct handler_response *rs)
{
    if (!rs) return;
    if (!rs->body_static) mem_free(rs->body);
    rs->body = NULL;
    rs->body_len = 0;
    rs->body_static = false;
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
    const struct route *r = find_route(rq->path);
    char path[256];
    if (!r) {
        clean_path(rq->path, path, sizeof path);
        struct problem pb = {0};
        problem_set(&pb, 404, "", "no such resource: %s", path);
        return set_problem(rs, &pb);
    }
    rs->endpoint = r->ep;
    const char *m = rq->method ? rq->method : "";
    bool ok = r->post ? !strcmp(m, "POST") : (!strcmp(m, "GET") || !strcmp(m, "HEAD"));
    if (!ok) {
        clean_path(rq->path, path, sizeof path);
        char meth[32];
        clean_path(m, meth, sizeof meth);
        struct problem pb = {0};
        problem_set(&pb, 405, "", "%s does not take %s; it takes %s", path, meth,
                    r->post ? "POST" : "GET and HEAD");
        set_problem(rs, &pb);
        snprintf(rs->allow, sizeof rs->allow, "%s", r->post ? "POST" : "GET, HEAD");
        rs->endpoint = r->ep;
        return rs->status;
    }
    if (r->post && !is_json_type(rq->content_type)) {
        char ct[256];
        clean_path(rq->content_type ? rq->content_type : "(none)", ct, sizeof ct);
        struct problem pb = {0};
        problem_set(&pb, 415, "", "the body must be application/json, not %s", ct);
        set_problem(rs, &pb);
        rs->endpoint = r->ep;
        return rs->status;
    }
    return 0;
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

static int do_render(const struct handler_env *env, const struct handler_request *rq,
                     struct handler_response *rs)
{
    double t0 = now();
    struct scene sc;
    struct problem pb = {0};
    memset(&sc, 0, sizeof sc);
    if (scene_parse(rq->body ? rq->body : "", rq->body_len, SCENE_FOR_RENDER, &env->limits, &sc,
                    &pb) != 0) {
        if (!pb.status) problem_set(&pb, 500, "", "the scene could not be read");
        return set_problem(rs, &pb);
    }
    double t1 = now();
    if (is_cancelled(env)) {
        scene_free(&sc);
        return abandoned(env, rs);
    }
    const struct phong_image *im = &sc.core.image;
    size_t nbytes = phong_image_bytes(&sc.core);
    void *px = mem_alloc(nbytes);
    if (!px) {
        scene_free(&sc);
        return oom(rs, "allocating the image");
    }
    struct phong_render_info info = {PHONG_PATH_AUTO, 0};
    int rc = phong_render_cancellable(&sc.core, env->path, env->threads ? env->threads : 1, px,
                                      &info, env->cancel);
    if (rc != 0) {
        mem_free(px);
        scene_free(&sc);
        if (rc == PHONG_CANCELLED) return abandoned(env, rs);
        problem_set(&pb, 500, "", "a render thread could not be started");
        return set_problem(rs, &pb);
    }
    double t2 = now();
    struct pngout_image pim = {px, im->region[2], im->region[3], im->bit_depth, im->alpha,
                               im->encoding == PHONG_ENCODING_SRGB};
    char *png = NULL;
    size_t len = 0;
    struct pngout_params pp = pngout_default_params(im->bit_depth);
    pp.threads = env->threads ? env->threads : 1;
    int r = pngout_encode(&pim, &pp, &png, &len);
    mem_free(px);
    scene_free(&sc);
    if (r != 0) return oom(rs, "encoding the PNG");
    if (is_cancelled(env)) {
        mem_free(png);
        return abandoned(env, rs);
    }
    double t3 = now();
    rs->status = 200;
    rs->content_type = "image/png";
    rs->body = png;
    rs->body_len = len;
    rs->body_static = false;
    rs->pixels_shaded = info.pixels_shaded;
    snprintf(rs->server_timing, sizeof rs->server_timing,
             "parse;dur=%.3f, shade;dur=%.3f, encode;dur=%.3f, path;desc=\"%s\"",
             (t1 - t0) * 1e3, (t2 - t1) * 1e3, (t3 - t2) * 1e3, phong_path_name(info.path));
    return 200;
}

static int do_intensities(const struct handler_env *env, const struct handler_request *rq,
                          struct handler_response *rs)
{
    double t0 = now();
    struct scene sc;
    struct problem pb = {0};
    memset(&sc, 0, sizeof sc);
    if (scene_parse_threads(rq->body ? rq->body : "", rq->body_len, SCENE_FOR_INTENSITIES,
                            &env->limits, env->threads ? env->threads : 1, &sc, &pb) != 0) {
        if (!pb.status) problem_set(&pb, 500, "", "the scene could not be read");
        return set_problem(rs, &pb);
    }
    double t1 = now();
    if (is_cancelled(env)) {
        scene_free(&sc);
        return abandoned(env, rs);
    }
    size_t n = sc.npoints;
    size_t sets = sc.terms ? 5 : 1;
    double(*buf)[3] = n ? mem_calloc(n * sets, sizeof *buf) : NULL;
    if (n && !buf) {
        scene_free(&sc);
        return oom(rs, "allocating the intensities");
    }
    struct phong_terms terms = {0};
    if (sc.terms) {
        terms.emission = buf + n;
        terms.ambient = buf + 2 * n;
        terms.diffuse = buf + 3 * n;
        terms.specular = buf + 4 * n;
    }
    if (phong_shade_points_cancellable(&sc.core, (const double(*)[3])sc.points, n, buf,
                                       sc.terms ? &terms : NULL, env->cancel) != 0) {
        mem_free(buf);
        scene_free(&sc);
        return abandoned(env, rs);
    }
    double t2 = now();
    size_t len = 0;
    /* env->threads is 1 when other renders or intensities are in flight
     * (the http layer): then the cores are taken already */
    char *json = intensities_to_json_mt((const double(*)[3])buf, n, sc.terms ? &terms : NULL,
                                        env->threads ? env->threads : 1, &len);
    mem_free(buf);
    scene_free(&sc);
    if (!json) return oom(rs, "writing the intensities");
    if (is_cancelled(env)) {
        mem_free(json);
        return abandoned(env, rs);
    }
    double t3 = now();
    rs->status = 200;
    rs->content_type = "application/json";
    rs->body = json;
    rs->body_len = len;
    rs->body_static = false;
    snprintf(rs->server_timing, sizeof rs->server_timing,
             "parse;dur=%.3f, shade;dur=%.3f, encode;dur=%.3f, path;desc=\"%s\"",
             (t1 - t0) * 1e3, (t2 - t1) * 1e3, (t3 - t2) * 1e3, phong_path_name(PHONG_PATH_DOUBLE));
    return 200;
}

int handler_handle(const struct handler_env *env, const struct handler_request *rq,
                   struct handler_response *rs)
{
    if (handler_precheck(rq, rs)) return rs->status;
    enum handler_endpoint ep = handler_route(rq->path);
    rs->endpoint = ep;
    int st;
    switch (ep) {
    case HANDLER_EP_RENDER:
        st = do_render(env, rq, rs);
        break;
    case HANDLER_EP_INTENSITIES:
        st = do_intensities(env, rq, rs);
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
        size_t len = 0;
        char *text = metrics_render(PHONGD_VERSION, &len);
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
    default:
        st = handler_error(rs, 404, "no such resource");
        break;
    }
    rs->endpoint = ep;
    return st;
}
