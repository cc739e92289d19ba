/* test_handler.c -- the request handler below the socket: routing, each error
 * class with its status, type and pointer, renders equal to the core's own
 * pixels, intensities equal to the core's own doubles, allocation failure. */
#include <cjson/cJSON.h>
#include <png.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../testhelp.h"
#include "util/alloc.h"
#include "service/cache.h"
#include "service/etag.h"
#include "service/handler.h"
#include "output/exr.h"
#include "output/pngout.h"
#include "output/pipeline.h"
#include "scene.h"

static struct handler_env env;

static int req(const char *method, const char *path, const char *ct, const char *body,
               struct handler_response *rs)
{
    struct handler_request rq = {method, path, ct, body, body ? strlen(body) : 0, NULL, NULL};
    return handler_handle(&env, &rq, rs);
}

/* A GET (or HEAD) with a raw query string and an optional If-None-Match. */
static int get(const char *method, const char *path, const char *query, const char *inm,
               struct handler_response *rs)
{
    struct handler_request rq = {method, path, NULL, NULL, 0, query, inm};
    return handler_handle(&env, &rq, rs);
}

/* A POST with If-None-Match. */
static int post_inm(const char *path, const char *body, const char *inm,
                    struct handler_response *rs)
{
    struct handler_request rq = {"POST", path, "application/json", body, strlen(body), NULL, inm};
    return handler_handle(&env, &rq, rs);
}

static int same_body(const struct handler_response *a, const struct handler_response *b)
{
    return a->status == 200 && b->status == 200 && a->body_len == b->body_len &&
           !memcmp(a->body, b->body, a->body_len) && !strcmp(a->content_type, b->content_type);
}

/* base64url of s, unpadded, into out */
static void b64url(const char *s, char *out)
{
    static const char al[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";
    size_t n = strlen(s), k = 0;
    const unsigned char *u = (const unsigned char *)s;
    for (size_t i = 0; i < n; i += 3) {
        unsigned v = (unsigned)u[i] << 16 | (i + 1 < n ? (unsigned)u[i + 1] << 8 : 0) |
                     (i + 2 < n ? u[i + 2] : 0);
        out[k++] = al[v >> 18 & 63];
        out[k++] = al[v >> 12 & 63];
        if (i + 1 < n) out[k++] = al[v >> 6 & 63];
        if (i + 2 < n) out[k++] = al[v & 63];
    }
    out[k] = 0;
}

static int is_problem(const struct handler_response *rs, int status, const char *pointer);

/* ETag, 304, GET ?scene=, the response cache and CORS, below the socket */
static void caching(void)
{
    struct handler_response a, b, c;
    const char *scene = "{\"sphere\":{},\"image\":{\"width\":8,\"height\":6}}";
    const char *spelled = "{\"image\":{\"height\":6,\"width\":8.0,\"samples\":1},"
                          "\"sphere\":{\"radius\":1e0}}";
    char q[512];
    strcpy(q, "scene=");
    b64url(scene, q + 6);

    req("POST", "/v1/render", "application/json", scene, &a);
    check(a.status == 200 && strlen(a.etag) == 34 && a.cache_control == NULL,
          "a POST render carries a strong ETag and no Cache-Control");
    req("POST", "/v1/render", "application/json", spelled, &b);
    check(b.status == 200 && !strcmp(a.etag, b.etag), "the same scene spelled otherwise has the same ETag");
    handler_response_free(&b);
    get("GET", "/v1/render", q, NULL, &b);
    check(same_body(&a, &b) && !strcmp(a.etag, b.etag), "GET ?scene= gives the POST's bytes and ETag");
    check(b.cache_control && !strcmp(b.cache_control, HANDLER_CACHE_CONTROL_GET),
          "a GET's 200 carries the Cache-Control for GETs");
    handler_response_free(&b);
    get("HEAD", "/v1/intensities", "scene=eyJzcGhlcmUiOnt9LCJwb2ludHMiOltbMCwwLDFdXX0", NULL, &b);
    check(b.status == 200 && b.etag[0] && !strcmp(b.content_type, "application/json"),
          "HEAD /v1/intensities?scene= is answered like GET");
    handler_response_free(&b);
    get("GET", "/v1/render", q, a.etag, &b);
    check(b.status == 304 && b.body_len == 0 && !strcmp(b.etag, a.etag) && b.cache_control,
          "If-None-Match with the tag is 304, no body, with the ETag and Cache-Control");
    handler_response_free(&b);
    post_inm("/v1/render", spelled, a.etag, &b);
    check(b.status == 304 && b.body_len == 0 && b.pixels_shaded == 0,
          "a POST with a matching If-None-Match is 304 too, nothing shaded");
    handler_response_free(&b);
    post_inm("/v1/render", scene, "\"00000000000000000000000000000000\"", &b);
    check(same_body(&a, &b), "another tag in If-None-Match: the 200");
    handler_response_free(&b);
    post_inm("/v1/render", "{\"sphere\":{\"radius\":-1}}", "*", &b);
    check(is_problem(&b, 422, "/sphere/radius") && b.etag[0] == 0,
          "If-None-Match: * on an invalid scene is its 422, without ETag");
    handler_response_free(&b);
    get("GET", "/v1/render", NULL, NULL, &b);
    check(is_problem(&b, 400, "") && b.etag[0] == 0, "GET /v1/render without ?scene= is 400");
    handler_response_free(&b);
    get("GET", "/v1/render", "scene=e30", NULL, &b);
    check(is_problem(&b, 422, "/sphere"), "GET with the scene {} is the POST's 422 at /sphere");
    handler_response_free(&b);
    get("GET", "/v1/render", "scene=eyJz", NULL, &b);
    check(is_problem(&b, 400, ""), "GET with truncated JSON is 400");
    handler_response_free(&b);

    /* the response cache */
    struct cache *cache = cache_create(1 << 20);
    env.cache = cache;
    req("POST", "/v1/render", "application/json", scene, &b);
    check(same_body(&a, &b) && strstr(b.server_timing, "cache;desc=\"miss\"") && b.pixels_shaded > 0,
          "with a cache, the first render is a miss, shaded");
    handler_response_free(&b);
    get("GET", "/v1/render", q, NULL, &b);
    check(same_body(&a, &b) && strstr(b.server_timing, "cache;desc=\"hit\"") && b.pixels_shaded == 0 &&
              !strcmp(b.etag, a.etag),
          "the same scene again (as a GET) is a hit: the same bytes and ETag, nothing shaded");
    handler_response_free(&b);
    req("POST", "/v1/render", "application/json",
        "{\"sphere\":{},\"image\":{\"width\":8,\"height\":6,\"background\":[0,0,1]}}", &b);
    check(b.status == 200 && strstr(b.server_timing, "miss") && strcmp(b.etag, a.etag) &&
              !(b.body_len == a.body_len && !memcmp(a.body, b.body, a.body_len)),
          "another scene is a miss, with its own bytes");
    handler_response_free(&b);
    req("POST", "/v1/intensities", "application/json", "{\"sphere\":{},\"points\":[[0,0,1]]}", &b);
    req("POST", "/v1/intensities", "application/json", "{\"sphere\":{},\"points\":[[0,0,1.0]]}", &c);
    check(b.status == 200 && c.status == 200 && strstr(c.server_timing, "hit") &&
              b.body_len == c.body_len && !memcmp(b.body, c.body, b.body_len),
          "intensities are cached by their points too");
    handler_response_free(&b);
    handler_response_free(&c);
    struct cache_stats st;
    cache_stats(cache, &st);
    check(st.hits == 2 && st.misses == 3 && st.entries == 3, "the cache counted 2 hits, 3 misses");
    /* allocation failure with the cache on: a 500 or the answer, never a wrong one */
    int wrong = 0;
    long k;
    for (k = 0; k < 400; k++) {
        mem_fail_after(k);
        get("GET", "/v1/render", q, NULL, &b);
        mem_fail_after(-1);
        if (b.status == 200 && !same_body(&a, &b)) wrong++;
        if (b.status != 200 && b.status != 500) wrong++;
        int done = b.status == 200;
        handler_response_free(&b);
        if (done && k > 20) break;
    }
    check(wrong == 0, "with the cache on, every failing allocation gives a 500 or the right bytes");
    env.cache = NULL;
    cache_destroy(cache);
    handler_response_free(&a);

    /* OPTIONS and CORS */
    req("OPTIONS", "/v1/render", NULL, NULL, &b);
    check(b.status == 204 && b.preflight && !strcmp(b.allow, "GET, HEAD, POST, OPTIONS") &&
              b.body_len == 0,
          "OPTIONS /v1/render is 204 with Allow");
    handler_cors(&env, "https://a.example", &b);
    check(!b.cors_origin[0] && !b.cors_vary, "CORS off: no CORS field at all");
    env.cors_origins = "https://a.example,http://b.example:8080";
    handler_cors(&env, "https://a.example", &b);
    check(!strcmp(b.cors_origin, "https://a.example") && b.cors_vary, "a listed origin is echoed, with Vary");
    handler_cors(&env, "http://b.example:8080", &b);
    check(!strcmp(b.cors_origin, "http://b.example:8080"), "the second origin of the list too");
    handler_cors(&env, "https://a.example.evil", &b);
    check(!b.cors_origin[0] && b.cors_vary, "an origin not in the list gets none (but Vary)");
    handler_cors(&env, "https://a.exampl", &b);
    check(!b.cors_origin[0], "nor does a prefix of a listed origin");
    handler_cors(&env, NULL, &b);
    check(!b.cors_origin[0] && b.cors_vary, "no Origin: no Allow-Origin");
    env.cors_origins = "*";
    handler_cors(&env, "https://x.example", &b);
    check(!strcmp(b.cors_origin, "*"), "with * any origin gets *");
    env.cors_origins = NULL;
    handler_response_free(&b);
    req("OPTIONS", "/healthz", NULL, NULL, &b);
    check(b.status == 405, "OPTIONS on /healthz stays 405");
    handler_response_free(&b);
}

/* status, problem+json, and the "status" and "pointer" members */
static int is_problem(const struct handler_response *rs, int status, const char *pointer)
{
    if (rs->status != status || strcmp(rs->content_type, "application/problem+json")) return 0;
    cJSON *j = cJSON_ParseWithLength(rs->body, rs->body_len);
    if (!j) return 0;
    cJSON *st = cJSON_GetObjectItemCaseSensitive(j, "status");
    cJSON *pt = cJSON_GetObjectItemCaseSensitive(j, "pointer");
    int ok = cJSON_IsNumber(st) && st->valueint == status && cJSON_IsString(pt) &&
             (!pointer || !strcmp(pt->valuestring, pointer)) &&
             cJSON_IsString(cJSON_GetObjectItemCaseSensitive(j, "type")) &&
             cJSON_IsString(cJSON_GetObjectItemCaseSensitive(j, "title")) &&
             cJSON_IsString(cJSON_GetObjectItemCaseSensitive(j, "detail"));
    if (!ok) printf("# got %d %.*s\n", rs->status, (int)rs->body_len, rs->body);
    cJSON_Delete(j);
    return ok;
}

/* How many allocations (through alloc.h) one request makes: a failure armed
 * after k allocations is still pending afterwards (the next mem_alloc fails)
 * exactly when the request made at most k. *status: the request's status. */
static long allocations(const char *path, const char *body, int *status)
{
    for (long k = 0; k < 100000; k++) {
        struct handler_response rs;
        mem_fail_after(k);
        req("POST", path, "application/json", body, &rs);
        void *probe = mem_alloc(1);
        mem_fail_after(-1);
        int st = rs.status;
        handler_response_free(&rs);
        if (!probe) {
            *status = st;
            return k;
        }
        mem_free(probe);
    }
    return -1;
}

struct mem {
    const unsigned char *p;
    size_t len, off;
};

static void read_cb(png_structp png, png_bytep out, size_t n)
{
    struct mem *m = png_get_io_ptr(png);
    if (m->off + n > m->len) png_error(png, "truncated");
    memcpy(out, m->p + m->off, n);
    m->off += n;
}

/* Decodes a PNG to the core's layout (16 bit in host order). Returns a
 * malloc'd buffer of *bytes bytes, or NULL. */
static unsigned char *decode(const char *data, size_t len, uint32_t *w, uint32_t *h, int *depth,
                             int *ch, size_t *bytes)
{
    png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png_create_info_struct(png);
    struct mem m = {(const unsigned char *)data, len, 0};
    unsigned char *volatile px = NULL;
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_read_struct(&png, &info, NULL);
        free(px);
        return NULL;
    }
    png_set_read_fn(png, &m, read_cb);
    png_read_info(png, info);
    *w = png_get_image_width(png, info);
    *h = png_get_image_height(png, info);
    *depth = png_get_bit_depth(png, info);
    *ch = png_get_channels(png, info);
    uint16_t one = 1;
    unsigned char little;
    memcpy(&little, &one, 1);
    if (*depth == 16 && little) png_set_swap(png);
    size_t stride = png_get_rowbytes(png, info);
    *bytes = stride * *h;
    px = malloc(*bytes + 1);
    for (uint32_t y = 0; y < *h; y++) png_read_row(png, px + y * stride, NULL);
    png_read_end(png, info);
    png_destroy_read_struct(&png, &info, NULL);
    return px;
}

/* The render through the handler equals phong_render() of the same scene. */
static void render_equals_core(const char *scene, const char *what)
{
    struct handler_response rs;
    req("POST", "/v1/render", "application/json", scene, &rs);
    checkf(rs.status == 200 && !strcmp(rs.content_type, "image/png"), "%s: 200 image/png", what);
    struct scene sc;
    struct problem pb = {0};
    if (rs.status != 200 ||
        scene_parse(scene, strlen(scene), SCENE_FOR_RENDER, &env.limits, &sc, &pb) != 0) {
        handler_response_free(&rs);
        return;
    }
    size_t n = phong_image_bytes(&sc.core);
    void *ref = mem_alloc(n);
    phong_render(&sc.core, PHONG_PATH_AUTO, ref, NULL);
    uint32_t w, h;
    int depth, ch;
    size_t bytes;
    unsigned char *px = decode(rs.body, rs.body_len, &w, &h, &depth, &ch, &bytes);
    checkf(px && w == sc.core.image.region[2] && h == sc.core.image.region[3] &&
               depth == (int)sc.core.image.bit_depth && ch == (sc.core.image.alpha ? 4 : 3) &&
               bytes == n && !memcmp(px, ref, n),
           "%s: the PNG decodes to exactly the core's pixels (%ux%u, %d bit, %d channels)", what,
           w, h, depth, ch);
    free(px);
    mem_free(ref);
    scene_free(&sc);
    handler_response_free(&rs);
}

/* The ETag keys the encoder's revision: an EXR's tag has EXROUT_REVISION in
 * it (raised when its chunks' deflate moved from zlib to ISA-L), a PNG's
 * only PNGOUT_REVISION, as before. */
static void tag_revisions(void)
{
    static const char *const scenes[2] = {
        "{\"sphere\":{},\"image\":{\"width\":8,\"height\":6,\"format\":\"exr\"}}",
        "{\"sphere\":{},\"image\":{\"width\":8,\"height\":6,\"bit_depth\":16}}"};
    for (int k = 0; k < 2; k++) {
        struct handler_response rs;
        req("POST", "/v1/render", "application/json", scenes[k], &rs);
        struct scene sc;
        struct problem pb = {0};
        struct limits lim = limits_default();
        char png_tag[ETAG_SIZE] = "", exr_tag[ETAG_SIZE] = "";
        int parsed = scene_parse(scenes[k], strlen(scenes[k]), SCENE_FOR_RENDER, &lim, &sc, &pb) == 0;
        if (parsed) {
            etag_scene(&sc, SCENE_FOR_RENDER, PHONGD_VERSION "+png" PNGOUT_REVISION, png_tag, NULL);
            etag_scene(&sc, SCENE_FOR_RENDER, PHONGD_VERSION "+png" PNGOUT_REVISION "+exr" EXROUT_REVISION,
                       exr_tag, NULL);
            scene_free(&sc);
        }
        if (k == 0)
            check(parsed && rs.status == 200 && !strcmp(rs.etag, exr_tag) && strcmp(rs.etag, png_tag),
                  "an EXR's ETag keys the EXR encoder's revision (" EXROUT_REVISION
                  "): not the tag an earlier build's zlib chunks had");
        else
            check(parsed && rs.status == 200 && !strcmp(rs.etag, png_tag),
                  "a PNG's ETag keys only the PNG encoder's revision: the same tag as before");
        handler_response_free(&rs);
    }
}

int main(void)
{
    mem_init_from_env();
    env = handler_env_default();
    env.limits.max_points = 100;
    struct handler_response rs;
    tag_revisions();

    /* routing */
    check(handler_route("/v1/render") == HANDLER_EP_RENDER &&
              handler_route("/v1/intensities?x=1") == HANDLER_EP_INTENSITIES &&
              handler_route("/metrics") == HANDLER_EP_METRICS &&
              handler_route("/v1/render/") == HANDLER_EP_OTHER,
          "routes: exact paths, query strings ignored, trailing slash is another path");
    check(!strcmp(handler_endpoint_name(HANDLER_EP_OPENAPI), "openapi") &&
              !strcmp(handler_endpoint_name(HANDLER_EP_COUNT), "other"),
          "endpoint labels");

    req("GET", "/nope", NULL, NULL, &rs);
    check(is_problem(&rs, 404, ""), "GET /nope is a 404 problem");
    handler_response_free(&rs);
    req("PUT", "/v1/render", NULL, NULL, &rs);
    check(is_problem(&rs, 405, "") && !strcmp(rs.allow, "GET, HEAD, POST, OPTIONS"),
          "PUT /v1/render is 405 with Allow: GET, HEAD, POST, OPTIONS");
    handler_response_free(&rs);
    req("POST", "/healthz", "application/json", "{}", &rs);
    check(is_problem(&rs, 405, "") && !strcmp(rs.allow, "GET, HEAD"),
          "POST /healthz is 405 with Allow: GET, HEAD");
    handler_response_free(&rs);
    req("DELETE", "/metrics", NULL, NULL, &rs);
    check(rs.status == 405 && !strcmp(rs.allow, "GET, HEAD"), "DELETE /metrics is 405");
    handler_response_free(&rs);

    const char *bad_types[] = {NULL, "text/plain", "application/jsonx", "application/x-www-form-urlencoded", ""};
    for (size_t i = 0; i < sizeof bad_types / sizeof bad_types[0]; i++) {
        req("POST", "/v1/render", bad_types[i], "{\"sphere\":{}}", &rs);
        checkf(is_problem(&rs, 415, ""), "Content-Type %s is 415", bad_types[i] ? bad_types[i] : "(none)");
        handler_response_free(&rs);
    }
    const char *good_types[] = {"application/json", "application/json; charset=utf-8", "Application/JSON",
                                "application/json;charset=UTF-8"};
    for (size_t i = 0; i < sizeof good_types / sizeof good_types[0]; i++) {
        req("POST", "/v1/render", good_types[i], "{\"sphere\":{},\"image\":{\"width\":8,\"height\":8}}", &rs);
        checkf(rs.status == 200, "Content-Type %s is accepted", good_types[i]);
        handler_response_free(&rs);
    }

    /* precheck alone: what the HTTP layer asks before reading a body */
    struct handler_request pre = {"POST", "/v1/render", "application/json", NULL, 0, NULL, NULL};
    check(handler_precheck(&pre, &rs) == 0, "precheck lets a POST /v1/render with JSON through");
    struct handler_request pre2 = {"PUT", "/v1/render", "application/json", NULL, 0, NULL, NULL};
    check(handler_precheck(&pre2, &rs) == 405 && rs.allow[0], "precheck answers 405 from the request line");
    handler_response_free(&rs);

    /* errors from the scene module */
    req("POST", "/v1/render", "application/json", "{\"sphere\":", &rs);
    check(is_problem(&rs, 400, NULL), "truncated JSON is 400");
    handler_response_free(&rs);
    req("POST", "/v1/render", "application/json", "", &rs);
    check(is_problem(&rs, 400, NULL), "an empty body is 400");
    handler_response_free(&rs);
    req("POST", "/v1/render", "application/json", "{\"sphere\":{\"radius\":0}}", &rs);
    check(is_problem(&rs, 422, "/sphere/radius"), "radius 0 is 422 at /sphere/radius");
    handler_response_free(&rs);
    req("POST", "/v1/render", "application/json", "{\"sphere\":{},\"lights\":[{\"type\":\"point\",\"positon\":[1,2,3]}]}", &rs);
    check(is_problem(&rs, 422, "/lights/0/positon"), "a misspelt key is 422 at its own pointer");
    handler_response_free(&rs);
    req("POST", "/v1/render", "application/json", "{\"sphere\":{},\"image\":{\"width\":4097,\"height\":4096}}", &rs);
    check(is_problem(&rs, 422, NULL), "4097x4096, more pixels than the limit, is 422");
    handler_response_free(&rs);
    {
        /* before the image is allocated: no more allocations than the same
         * document refused for a width of 0 (same JSON, same problem body) */
        int s_big = 0, s_zero = 0;
        long n_big = allocations("/v1/render", "{\"sphere\":{},\"image\":{\"width\":4097,\"height\":4096}}", &s_big);
        long n_zero = allocations("/v1/render", "{\"sphere\":{},\"image\":{\"width\":0,\"height\":4096}}", &s_zero);
        printf("# allocations: %ld for 4097x4096, %ld for width 0\n", n_big, n_zero);
        checkf(s_big == 422 && s_zero == 422 && n_big >= 0 && n_big == n_zero,
               "the 4097x4096 422 makes no allocation beyond a width-0 422's (%ld and %ld), so "
               "none for the image", n_big, n_zero);
    }
    req("POST", "/v1/render", "application/json", "{\"sphere\":{},\"points\":[[0,0,1]]}", &rs);
    check(is_problem(&rs, 422, "/points"), "points on /v1/render is 422 at /points");
    handler_response_free(&rs);
    req("POST", "/v1/intensities", "application/json", "{\"sphere\":{}}", &rs);
    check(is_problem(&rs, 422, NULL), "intensities without points is 422");
    handler_response_free(&rs);

    /* renders equal the core's own pixels */
    render_equals_core("{\"sphere\":{},\"image\":{\"width\":64,\"height\":48}}", "default 64x48 8-bit");
    render_equals_core("{\"sphere\":{\"radius\":1},\"material\":{\"specular\":[0.5,0.5,0.5],\"shininess\":30},"
                       "\"image\":{\"width\":40,\"height\":30,\"bit_depth\":16,\"alpha\":true,"
                       "\"encoding\":\"srgb\",\"samples\":2}}",
                       "16-bit sRGB RGBA 2x2 samples");
    render_equals_core("{\"sphere\":{},\"image\":{\"width\":50,\"height\":40,\"region\":[10,5,20,7]}}",
                       "a 20x7 region");

    req("POST", "/v1/render", "application/json", "{\"sphere\":{},\"image\":{\"width\":16,\"height\":16}}", &rs);
    check(rs.status == 200 && strstr(rs.server_timing, "parse;dur=") && strstr(rs.server_timing, "shade;dur=") &&
              strstr(rs.server_timing, "encode;dur=") && strstr(rs.server_timing, "path;desc=\""),
          "a render's Server-Timing has parse, shade, encode and the arithmetic path");
    check(rs.pixels_shaded > 0 && rs.pixels_shaded <= 256, "pixels shaded are reported");
    printf("# Server-Timing: %s\n", rs.server_timing);
    handler_response_free(&rs);

    /* intensities equal the core's own doubles */
    const char *isc = "{\"sphere\":{\"center\":[1,2,3],\"radius\":2},\"material\":{\"specular\":[1,1,1],"
                      "\"shininess\":7},\"points\":[[1,2,9],[3,3,3],[-1,0.5,4],[1,2,-1]],\"terms\":true}";
    req("POST", "/v1/intensities", "application/json", isc, &rs);
    check(rs.status == 200 && !strcmp(rs.content_type, "application/json"), "intensities: 200 application/json");
    struct scene sc;
    struct problem pb = {0};
    if (rs.status == 200 && scene_parse(isc, strlen(isc), SCENE_FOR_INTENSITIES, &env.limits, &sc, &pb) == 0) {
        size_t n = sc.npoints;
        double(*ref)[3] = mem_calloc(5 * n, sizeof *ref);
        struct phong_terms t = {ref + n, ref + 2 * n, ref + 3 * n, ref + 4 * n};
        phong_shade_points(&sc.core, (const double(*)[3])sc.points, n, ref, &t, NULL);
        cJSON *j = cJSON_ParseWithLength(rs.body, rs.body_len);
        cJSON *rgb = cJSON_GetObjectItemCaseSensitive(j, "rgb");
        cJSON *terms = cJSON_GetObjectItemCaseSensitive(j, "terms");
        const char *names[5] = {"rgb", "emission", "ambient", "diffuse", "specular"};
        int exact = cJSON_GetArraySize(rgb) == (int)n && cJSON_IsObject(terms);
        for (int s = 1; s < 5 && exact; s++)
            exact &= cJSON_GetArraySize(cJSON_GetObjectItemCaseSensitive(terms, names[s])) == (int)n;
        /* the numbers in body order are rgb, emission, ambient, diffuse, specular:
         * read each with strtod (cJSON's own printing is not exact) */
        size_t k = 0;
        for (size_t i = 1; i < rs.body_len && exact; i++) {
            char ch = rs.body[i], prev = rs.body[i - 1];
            if ((prev == '[' || prev == ',') && (ch == '-' || (ch >= '0' && ch <= '9'))) {
                double v = strtod(rs.body + i, NULL);
                exact &= k < 15 * n && v == ref[k / 3][k % 3];
                if (!exact) printf("# number %zu: %.17g vs %.17g\n", k, v, ref[k / 3][k % 3]);
                k++;
            }
        }
        exact &= k == 15 * n;
        check(exact, "intensities and all four terms read back as exactly the core's doubles");
        cJSON_Delete(j);
        mem_free(ref);
        scene_free(&sc);
    }
    handler_response_free(&rs);
    req("POST", "/v1/intensities", "application/json", "{\"sphere\":{},\"points\":[[0,0,1]]}", &rs);
    check(rs.status == 200 && !strstr(rs.body, "terms"), "no terms unless asked");
    handler_response_free(&rs);

    /* the GET endpoints */
    req("GET", "/healthz", NULL, NULL, &rs);
    check(rs.status == 200 && rs.body_len == 3 && !memcmp(rs.body, "ok\n", 3), "GET /healthz is 200 ok");
    handler_response_free(&rs);
    req("HEAD", "/healthz", NULL, NULL, &rs);
    check(rs.status == 200 && rs.body_len == 3, "HEAD /healthz is answered like GET (the HTTP layer drops the body)");
    handler_response_free(&rs);
    req("GET", "/readyz", NULL, NULL, &rs);
    check(rs.status == 200, "GET /readyz is 200 while serving");
    handler_response_free(&rs);
    env.draining = true;
    req("GET", "/readyz", NULL, NULL, &rs);
    check(is_problem(&rs, 503, "") && rs.retry_after > 0, "GET /readyz is 503 with Retry-After while draining");
    handler_response_free(&rs);
    env.draining = false;
    req("GET", "/metrics", NULL, NULL, &rs);
    check(rs.status == 200 && strstr(rs.content_type, "text/plain") &&
              strstr(rs.body, "phongd_build_info{version=\"" PHONGD_VERSION "\"} 1") &&
              strstr(rs.body, "# TYPE phongd_request_duration_seconds histogram"),
          "GET /metrics is the Prometheus text with build info");
    handler_response_free(&rs);
    req("GET", "/v1/openapi.yaml", NULL, NULL, &rs);
    FILE *f = fopen("api/openapi.yaml", "rb");
    char *doc = NULL;
    long dl = 0;
    if (f) {
        fseek(f, 0, SEEK_END);
        dl = ftell(f);
        fseek(f, 0, SEEK_SET);
        doc = malloc((size_t)dl + 1);
        if (fread(doc, 1, (size_t)dl, f) != (size_t)dl) dl = -1;
        fclose(f);
    }
    check(rs.status == 200 && doc && rs.body_len == (size_t)dl && !memcmp(rs.body, doc, (size_t)dl),
          "GET /v1/openapi.yaml serves api/openapi.yaml byte for byte");
    free(doc);
    handler_response_free(&rs);

    /* the playground: GET / is ui/index.html; every embedded file is routed,
     * served with its media type and the Content-Security-Policy */
    req("GET", "/", NULL, NULL, &rs);
    check(rs.status == 200 && rs.endpoint == HANDLER_EP_UI &&
              !strcmp(rs.content_type, "text/html; charset=utf-8") && rs.csp &&
              strstr(rs.csp, "default-src 'none'") && strstr(rs.csp, "script-src 'self'") &&
              !strstr(rs.csp, "unsafe") && rs.body_len > 0 && !memcmp(rs.body, "<!doctype html>", 15),
          "GET / is the playground's page, with a strict Content-Security-Policy");
    handler_response_free(&rs);
    check(handler_ui_files_count >= 4, "the playground has its page, script, styles and icon");
    for (size_t i = 0; i < handler_ui_files_count; i++) {
        const struct handler_ui_file *uf = &handler_ui_files[i];
        bool page = !strcmp(uf->path, "/ui/index.html"); /* served at / */
        req("GET", page ? "/" : uf->path, NULL, NULL, &rs);
        checkf(rs.status == 200 && !strcmp(rs.content_type, uf->content_type) && rs.csp &&
                   rs.body_len == uf->len && !memcmp(rs.body, uf->data, uf->len) &&
                   handler_route(page ? "/" : uf->path) == HANDLER_EP_UI,
               "GET %s serves %s as %s", page ? "/" : uf->path, uf->path, uf->content_type);
        handler_response_free(&rs);
    }
    req("GET", "/ui/nope.js", NULL, NULL, &rs);
    check(is_problem(&rs, 404, "") && !rs.csp, "GET /ui/nope.js is a 404 problem");
    handler_response_free(&rs);
    req("POST", "/", "application/json", "{}", &rs);
    check(is_problem(&rs, 405, "") && !strcmp(rs.allow, "GET, HEAD"), "POST / is 405 with Allow: GET, HEAD");
    handler_response_free(&rs);
    req("GET", "/metrics", NULL, NULL, &rs);
    check(rs.status == 200 && !rs.csp, "the API's answers carry no Content-Security-Policy");
    handler_response_free(&rs);
    check(!strcmp(handler_endpoint_name(HANDLER_EP_UI), "ui"), "the playground's endpoint label is ui");

    check(handler_error(&rs, 503, "busy") == 503 && is_problem(&rs, 503, "") && rs.retry_after > 0,
          "handler_error builds a 503 problem with Retry-After");
    handler_response_free(&rs);
    handler_response_free(&rs);
    check(rs.body == NULL, "freeing a response twice is harmless");

    /* allocation failure at every step: 500 problem or the normal answer, never a crash or a leak */
    const char *paths[3][2] = {{"/v1/render", "{\"sphere\":{},\"image\":{\"width\":8,\"height\":8,\"alpha\":true}}"},
                               {"/v1/intensities", "{\"sphere\":{},\"points\":[[0,0,1],[1,0,0]],\"terms\":true}"},
                               {"/metrics", NULL}};
    for (int p = 0; p < 3; p++) {
        int fails = 0, wrong = 0;
        long k;
        for (k = 0; k < 2000; k++) {
            mem_fail_after(k);
            req(p == 2 ? "GET" : "POST", paths[p][0], "application/json", paths[p][1], &rs);
            mem_fail_after(-1);
            int st = rs.status;
            if (st == 200) {
                handler_response_free(&rs);
                break;
            }
            fails++;
            if (st != 500 || strcmp(rs.content_type, "application/problem+json")) wrong++;
            handler_response_free(&rs);
        }
        checkf(wrong == 0 && k < 2000,
               "%s: each of the first %d allocations failing gives a 500 problem, then 200", paths[p][0], fails);
    }
    caching();

    /* a set cancellation flag: the deadline's 503, never a partial answer */
    {
        atomic_int flag;
        atomic_init(&flag, 1);
        struct handler_env e2 = env;
        e2.cancel = &flag;
        e2.deadline = 7;
        const char *cases[2][2] = {{"/v1/render", "{\"sphere\": {}}"},
                                   {"/v1/intensities", "{\"sphere\": {}, \"points\": [[0, 0, 1]]}"}};
        for (int p = 0; p < 2; p++) {
            struct handler_request rq = {"POST", cases[p][0], "application/json", cases[p][1],
                                         strlen(cases[p][1]), NULL, NULL};
            handler_handle(&e2, &rq, &rs);
            checkf(is_problem(&rs, 503, "") && rs.cancelled && rs.retry_after == 7 &&
                       strstr(rs.body, "urn:phongd:problem:deadline") &&
                       strstr(rs.body, "deadline of 7 s"),
                   "%s with its cancellation flag set: 503 deadline problem, Retry-After 7", cases[p][0]);
            handler_response_free(&rs);
        }
        atomic_store(&flag, 0);
        struct handler_request rq = {"POST", "/v1/render", "application/json", "{\"sphere\": {}}", 14,
                                     NULL, NULL};
        handler_handle(&e2, &rq, &rs);
        check(rs.status == 200 && !rs.cancelled, "an unset flag: 200");
        handler_response_free(&rs);
    }

    /* env.stream: the 200 comes as a pipeline on the parsed scene, whose
     * blocks are the whole answer's bytes; errors stay whole problems */
    {
        struct handler_env es = env;
        es.stream = true;
        es.threads = 2;
        const char *cases[4][2] = {
            {"/v1/render", "{\"sphere\": {}, \"image\": {\"width\": 97, \"height\": 61}}"},
            {"/v1/render", "{\"sphere\": {}, \"image\": {\"width\": 40, \"height\": 33, \"format\": \"exr\", "
                           "\"bit_depth\": 32, \"alpha\": true}}"},
            {"/v1/intensities", "{\"sphere\": {}, \"points\": [[0, 0, 1], [1, 2, 3]], \"terms\": true}"},
            {"/v1/render", "{\"sphere\": {\"radius\": 0}}"}};
        for (int c = 0; c < 4; c++) {
            struct handler_request rq = {"POST", cases[c][0], "application/json", cases[c][1],
                                         strlen(cases[c][1]), NULL, NULL};
            struct handler_response whole, streamed;
            handler_handle(&env, &rq, &whole);
            handler_handle(&es, &rq, &streamed);
            if (c == 3) {
                check(streamed.stream == NULL && streamed.status == 422 && whole.status == 422 &&
                          streamed.body_len == whole.body_len && !memcmp(streamed.body, whole.body, whole.body_len),
                      "streaming: a bad scene is the same whole 422 problem");
            } else {
                char *joined = NULL;
                size_t len = 0;
                struct pipeline_block b;
                enum pipeline_result r = PIPELINE_DONE;
                while (streamed.stream && (r = pipeline_next(streamed.stream, &b)) == PIPELINE_BLOCK) {
                    joined = realloc(joined, len + b.len);
                    memcpy(joined + len, b.data, b.len);
                    len += b.len;
                    mem_free(b.data);
                }
                checkf(streamed.status == 200 && streamed.stream && !streamed.body && r == PIPELINE_DONE &&
                           len == whole.body_len && !memcmp(joined, whole.body, len) &&
                           !strcmp(streamed.content_type, whole.content_type) &&
                           !strcmp(streamed.etag, whole.etag),
                       "streaming %s: a 200 whose blocks are the whole answer, its type and ETag", cases[c][0]);
                free(joined);
            }
            handler_response_free(&whole);
            handler_response_free(&streamed);
            handler_response_free(&streamed); /* twice is safe */
        }
    }
    return test_report("test_handler");
}
