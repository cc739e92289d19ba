/* fuzz_fastparse.c -- libFuzzer: the fast "points" reader against the general
 * path. scene_parse() (which reads a plain root "points" array in json_check)
 * and scene_parse_general() (cJSON for every value) must give the same
 * outcome on every input: the same scene bit for bit, or the same problem
 * (status, pointer, detail). The first byte picks the endpoint (bit 0:
 * intensities) and small limits (bit 1), as in fuzz_scene.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "util/alloc.h"
#include "scene/json_check.h"
#include "scene/scene_test.h"
#include "scene.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void require(int ok)
{
    if (!ok) abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1) return 0;
    enum scene_endpoint ep = data[0] & 1 ? SCENE_FOR_INTENSITIES : SCENE_FOR_RENDER;
    struct limits lim = limits_default();
    if (data[0] & 2) {
        lim.max_pixels = 1000;
        lim.max_points = 3;
        lim.max_lights = 2;
    }
    size_t len = size - 1;
    char *body = malloc(len ? len : 1); /* exactly len bytes: ASan sees a read past the end */
    if (!body) return 0;
    if (len) memcpy(body, data + 1, len);
    struct scene f, g;
    struct problem pf, pg;
    memset(&pf, 0, sizeof pf);
    memset(&pg, 0, sizeof pg);
    int rf = scene_parse(body, len, ep, &lim, &f, &pf);
    int rg = scene_parse_general(body, len, ep, &lim, &g, &pg);
    require(rf == rg);
    if (rf == 0) {
        require(f.npoints == g.npoints && f.core.nlights == g.core.nlights && f.terms == g.terms);
        if (f.npoints) require(memcmp(f.points, g.points, f.npoints * sizeof *f.points) == 0);
        if (f.core.nlights)
            require(memcmp(f.lights, g.lights, f.core.nlights * sizeof *f.lights) == 0);
        struct phong_scene x = f.core, y = g.core;
        x.lights = y.lights = NULL;
        require(memcmp(&x, &y, sizeof x) == 0);
        scene_free(&f);
        scene_free(&g);
    } else {
        require(pf.status == pg.status && strcmp(pf.pointer, pg.pointer) == 0 &&
                strcmp(pf.detail, pg.detail) == 0);
    }
    /* json_check alone: the same verdict and value count with the fast reader */
    struct json_check ja, jb;
    struct problem qa, qb;
    memset(&qa, 0, sizeof qa);
    memset(&qb, 0, sizeof qb);
    int ca = json_check_opts(body, len, JSON_CHECK_FAST_POINTS, NULL, &ja, &qa);
    int cb = json_check_opts(body, len, 0, NULL, &jb, &qb);
    require(ca == cb);
    if (ca == 0) {
        require(ja.nvalues == jb.nvalues);
        json_check_free(&ja);
        json_check_free(&jb);
    } else {
        require(qa.status == qb.status && strcmp(qa.detail, qb.detail) == 0);
    }
    free(body);
    return 0;
}
