/* fuzz_scene.c -- libFuzzer entry over scene_parse() for both endpoints.
 *
 * The first byte picks the endpoint and the limits (so the limit checks are
 * reached with small numbers too); the rest is the body. Beyond "no crash, no
 * leak, no UB" (the sanitizers), it checks the parser's own promises: on
 * success every field is in range; on failure the problem is a 400 or 422
 * (never a 500: json_check and cJSON agree on what is JSON), the same on a
 * second parse, and its JSON rendering starts and ends right.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "util/alloc.h"
#include "scene.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void require(int ok)
{
    if (!ok) abort();
}

static void check_scene(const struct scene *sc, const struct limits *lim, int intens)
{
    const struct phong_scene *s = &sc->core;
    require(s->radius >= 1e-100 && s->radius <= 1e100);
    require(s->nlights <= lim->max_lights || s->nlights == 2);
    require(s->camera.fov > 0 && s->camera.fov < 180);
    require(s->camera.view_height > 0);
    require(s->image.width >= 1 && s->image.height >= 1);
    require((uint64_t)s->image.width * s->image.height <= lim->max_pixels);
    require(s->image.samples >= 1 && s->image.samples <= 16);
    require(s->image.bit_depth == 8 || s->image.bit_depth == 16);
    require(s->image.region[2] >= 1 && s->image.region[3] >= 1);
    require((uint64_t)s->image.region[0] + s->image.region[2] <= s->image.width);
    require((uint64_t)s->image.region[1] + s->image.region[3] <= s->image.height);
    for (size_t i = 0; i < s->nlights; i++) {
        const struct phong_light *l = &s->lights[i];
        if (l->type == PHONG_LIGHT_DIRECTIONAL || l->type == PHONG_LIGHT_SPOT)
            require(l->direction[0] != 0 || l->direction[1] != 0 || l->direction[2] != 0);
        if (l->type == PHONG_LIGHT_SPOT)
            require((l->cutoff >= 0 && l->cutoff <= 90) || l->cutoff == 180);
        for (int k = 0; k < 3; k++)
            require(isfinite(l->diffuse[k]) && l->diffuse[k] >= 0);
    }
    if (intens) {
        require(sc->npoints >= 1 && sc->npoints <= lim->max_points);
        for (size_t i = 0; i < sc->npoints; i++)
            require(sc->points[i][0] != s->center[0] || sc->points[i][1] != s->center[1] ||
                    sc->points[i][2] != s->center[2]);
    } else {
        require(sc->npoints == 0 && sc->points == NULL);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1) return 0;
    int intens = data[0] & 1;
    struct limits lim = limits_default();
    if (data[0] & 2) {
        lim.max_pixels = 1000;
        lim.max_points = 3;
        lim.max_lights = 2;
    }
    size_t len = size - 1;
    /* A copy of exactly len bytes, so ASan sees any read past the end. */
    char *body = malloc(len ? len : 1);
    if (!body) return 0;
    if (len) memcpy(body, data + 1, len);
    struct scene sc;
    struct problem pb;
    memset(&pb, 0, sizeof pb);
    int rc =
        scene_parse(body, len, intens ? SCENE_FOR_INTENSITIES : SCENE_FOR_RENDER, &lim, &sc, &pb);
    if (rc == 0) {
        require(pb.status == 0);
        check_scene(&sc, &lim, intens);
        scene_free(&sc);
    } else {
        /* 500 is for out of memory only, which the fuzzer never causes: a 500
         * here means json_check() and cJSON disagree about the text. */
        require(pb.status == 400 || pb.status == 422);
        require(pb.pointer[0] == '\0' || pb.pointer[0] == '/');
        /* deterministic: the same body gives the same problem */
        struct scene again;
        struct problem pb2;
        memset(&pb2, 0, sizeof pb2);
        require(scene_parse(body, len, intens ? SCENE_FOR_INTENSITIES : SCENE_FOR_RENDER, &lim,
                            &again, &pb2) == -1);
        require(pb2.status == pb.status && strcmp(pb2.pointer, pb.pointer) == 0 &&
                strcmp(pb2.detail, pb.detail) == 0);
        size_t n = 0;
        char *j = problem_to_json(&pb, &n);
        if (j) {
            require(n > 2 && j[0] == '{' && j[n - 1] == '}' && strlen(j) == n);
            mem_free(j);
        }
    }
    free(body);
    return 0;
}
