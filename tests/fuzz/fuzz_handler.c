/* fuzz_handler.c -- libFuzzer target: the whole request handler below the socket.
 *
 * Input format (text, so the seed corpus and the dictionary stay readable):
 *
 *   METHOD PATH CONTENT-TYPE [fail=N]\n
 *   BODY...
 *
 * CONTENT-TYPE "-" means no Content-Type header; "fail=N" makes the Nth
 * allocation after the request starts fail (alloc.h's hook), so the fuzzer
 * explores the out-of-memory paths too. An input without a newline is a body
 * for POST /v1/render application/json.
 *
 * The handler runs with small limits (64 x 64 pixels, 256 points, 8 lights,
 * 64 KiB bodies) so that every iteration is fast yet reaches the core and
 * both encoders. Checked on every response:
 *   - a status in 200..599, a content type, a body pointer when there are bytes;
 *   - an error (>= 400) is application/problem+json whose "status" is the status;
 *   - 405 carries Allow, 503 carries Retry-After;
 *   - a 200 render is a PNG that libpng decodes completely, of the region's size,
 *     or (image/x-exr, 1.1) an OpenEXR file that OpenEXRCore decodes completely,
 *     whose data window is the region;
 *   - a 200 intensities is {"rgb": [[r, g, b], ...]} with every number in [0, 1];
 *   - with no allocation failure injected, no 500;
 *   - with one injected, the status is what it is without one, or 500.
 * Leaks are caught by LeakSanitizer (libFuzzer's -detect_leaks, on by default).
 */
#include <cjson/cJSON.h>
#include <png.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "util/alloc.h"
#include "service/handler.h"
#include "../tools/exrread.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define FUZZ_CHECK(cond, what)                                                             \
    do {                                                                                   \
        if (!(cond)) {                                                                     \
            fprintf(stderr, "fuzz_handler: %s (status %d, %s %s)\n", what, rs.status,      \
                    method, path);                                                         \
            abort();                                                                       \
        }                                                                                  \
    } while (0)

static struct handler_env fuzz_env(void)
{
    struct handler_env env = handler_env_default();
    env.limits.max_body = 64 * 1024;
    env.limits.max_pixels = 64 * 64;
    env.limits.max_points = 256;
    env.limits.max_lights = 8;
    env.threads = 1;
    return env;
}

/* Splits the first line into up to four tokens; returns the body's offset. */
static size_t parse_head(const uint8_t *data, size_t size, char *method, char *path, char *ctype,
                         long *fail)
{
    const uint8_t *nl = memchr(data, '\n', size < 4096 ? size : 4096);
    strcpy(method, "POST");
    strcpy(path, "/v1/render");
    strcpy(ctype, "application/json");
    *fail = -1;
    if (!nl) return 0;
    char line[4096];
    size_t n = (size_t)(nl - data);
    memcpy(line, data, n);
    line[n] = '\0';
    if (strlen(line) != n) return n + 1; /* a NUL in the line: defaults, body after it */
    char *save = NULL;
    char *tok[4] = {0};
    int k = 0;
    for (char *t = strtok_r(line, " ", &save); t && k < 4; t = strtok_r(NULL, " ", &save))
        tok[k++] = t;
    if (tok[0]) snprintf(method, 64, "%s", tok[0]);
    if (tok[1]) snprintf(path, 1024, "%s", tok[1]);
    if (tok[2]) snprintf(ctype, 256, "%s", tok[2]);
    if (tok[3] && strncmp(tok[3], "fail=", 5) == 0) *fail = strtol(tok[3] + 5, NULL, 10) % 4096;
    return n + 1;
}

/* Decodes a PNG fully with libpng's simplified API; returns 0 and its size. */
static int png_decodes(const char *buf, size_t len, uint32_t *w, uint32_t *h)
{
    png_image img;
    memset(&img, 0, sizeof img);
    img.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_memory(&img, buf, len)) return -1;
    img.format = PNG_FORMAT_RGBA;
    size_t bytes = PNG_IMAGE_SIZE(img);
    void *px = malloc(bytes ? bytes : 1);
    if (!px) {
        png_image_free(&img);
        return -1;
    }
    int ok = png_image_finish_read(&img, NULL, px, 0, NULL);
    free(px);
    *w = img.width;
    *h = img.height;
    png_image_free(&img);
    return ok ? 0 : -1;
}

/* The region a valid render body asks for (width x height, or the region). */
static void expected_size(const char *body, size_t len, uint32_t *w, uint32_t *h)
{
    *w = *h = 0;
    cJSON *j = cJSON_ParseWithLength(body, len);
    if (!j) return;
    cJSON *im = cJSON_GetObjectItemCaseSensitive(j, "image");
    cJSON *wd = cJSON_GetObjectItemCaseSensitive(im, "width");
    cJSON *ht = cJSON_GetObjectItemCaseSensitive(im, "height");
    cJSON *rg = cJSON_GetObjectItemCaseSensitive(im, "region");
    *w = cJSON_IsNumber(wd) ? (uint32_t)wd->valuedouble : 512;
    *h = cJSON_IsNumber(ht) ? (uint32_t)ht->valuedouble : 512;
    if (cJSON_IsArray(rg) && cJSON_GetArraySize(rg) == 4) {
        *w = (uint32_t)cJSON_GetArrayItem(rg, 2)->valuedouble;
        *h = (uint32_t)cJSON_GetArrayItem(rg, 3)->valuedouble;
    }
    cJSON_Delete(j);
}

static int run_once(const struct handler_env *env, const struct handler_request *rq, long fail,
                    struct handler_response *rs)
{
    memset(rs, 0, sizeof *rs);
    mem_fail_after(fail);
    int st = handler_handle(env, rq, rs);
    mem_fail_after(-1);
    return st;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static struct handler_env env;
    static int inited;
    if (!inited) {
        env = fuzz_env();
        inited = 1;
    }
    char method[64], path[1024], ctype[256];
    long fail;
    size_t off = parse_head(data, size, method, path, ctype, &fail);
    /* a query in the path is the GET's (the HTTP layer hands it over apart) */
    const char *query = strchr(path, '?');
    struct handler_request rq = {method, path, strcmp(ctype, "-") ? ctype : NULL,
                                 (const char *)data + off, size - off,
                                 query ? query + 1 : NULL, NULL};
    if (rq.body_len == 0) rq.body = NULL;

    struct handler_response rs;
    int plain = -1;
    if (fail >= 0) { /* the status without a failure, to compare with */
        run_once(&env, &rq, -1, &rs);
        plain = rs.status;
        handler_response_free(&rs);
    }
    int st = run_once(&env, &rq, fail, &rs);

    FUZZ_CHECK(st == rs.status, "return value differs from resp->status");
    FUZZ_CHECK(rs.status >= 200 && rs.status <= 599, "status out of range");
    FUZZ_CHECK(rs.content_type != NULL, "no content type");
    FUZZ_CHECK(rs.body_len == 0 || rs.body != NULL, "body_len without a body");
    if (fail < 0) FUZZ_CHECK(rs.status != 500, "500 without an allocation failure");
    else FUZZ_CHECK(rs.status == plain || rs.status == 500,
                    "an allocation failure gave neither the normal status nor 500");
    if (rs.status == 405) FUZZ_CHECK(rs.allow[0] != '\0', "405 without Allow");
    if (rs.status == 503) FUZZ_CHECK(rs.retry_after > 0, "503 without Retry-After");
    if (rs.status >= 400) {
        FUZZ_CHECK(strcmp(rs.content_type, "application/problem+json") == 0,
                   "error not application/problem+json");
        cJSON *j = cJSON_ParseWithLength(rs.body, rs.body_len);
        FUZZ_CHECK(j != NULL, "problem body is not JSON");
        cJSON *s = cJSON_GetObjectItemCaseSensitive(j, "status");
        int ok = cJSON_IsNumber(s) && s->valuedouble == rs.status &&
                 cJSON_IsString(cJSON_GetObjectItemCaseSensitive(j, "title")) &&
                 cJSON_IsString(cJSON_GetObjectItemCaseSensitive(j, "pointer"));
        cJSON_Delete(j);
        FUZZ_CHECK(ok, "problem body lacks status/title/pointer");
    } else if (rs.status == 200 && rs.endpoint == HANDLER_EP_RENDER && strcmp(method, "POST") == 0) {
        uint32_t w = 0, h = 0, ew, eh;
        if (strcmp(rs.content_type, "image/x-exr") == 0) {
            struct exrread d;
            FUZZ_CHECK(exrread(rs.body, rs.body_len, &d) == 0, "render 200 is not a whole EXR");
            free(d.px);
            w = (uint32_t)(d.x1 - d.x0 + 1);
            h = (uint32_t)(d.y1 - d.y0 + 1);
        } else {
            FUZZ_CHECK(strcmp(rs.content_type, "image/png") == 0, "render 200 neither image/png nor image/x-exr");
            FUZZ_CHECK(png_decodes(rs.body, rs.body_len, &w, &h) == 0, "render 200 is not a whole PNG");
        }
        expected_size(rq.body, rq.body_len, &ew, &eh);
        FUZZ_CHECK(ew == 0 || (w == ew && h == eh), "image size is not the region's");
    } else if (rs.status == 200 && rs.endpoint == HANDLER_EP_INTENSITIES) {
        cJSON *j = cJSON_ParseWithLength(rs.body, rs.body_len);
        FUZZ_CHECK(j != NULL, "intensities 200 is not JSON");
        cJSON *rgb = cJSON_GetObjectItemCaseSensitive(j, "rgb");
        int ok = cJSON_IsArray(rgb) && cJSON_GetArraySize(rgb) > 0;
        cJSON *tri;
        cJSON_ArrayForEach(tri, rgb) {
            if (!cJSON_IsArray(tri) || cJSON_GetArraySize(tri) != 3) ok = 0;
            cJSON *v;
            cJSON_ArrayForEach(v, tri) {
                if (!cJSON_IsNumber(v) || !(v->valuedouble >= 0.0 && v->valuedouble <= 1.0)) ok = 0;
            }
        }
        cJSON_Delete(j);
        FUZZ_CHECK(ok, "intensities rgb not triples in [0, 1]");
    }
    handler_response_free(&rs);
    return 0;
}
