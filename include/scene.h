/* scene.h -- a request body in, a validated scene (or the first problem) out.
 *
 *   struct scene sc;
 *   struct problem pb = {0};
 *   struct limits lim = limits_default();
 *   if (scene_parse(body, len, SCENE_FOR_RENDER, &lim, &sc, &pb) != 0) {
 *       // pb.status is 400 (not JSON / not UTF-8 / duplicate key) or 422
 *   } else {
 *       phong_render(&sc.core, ...);
 *       scene_free(&sc);
 *   }
 *
 * The contract (shared/scene-v1.md) is the source: every default filled in
 * (eye and look_at from the sphere, the two default lights), every rule
 * checked, unknown keys rejected with the key's own pointer and the closest
 * valid key suggested. The first error in document order wins.
 */
#ifndef PHONGD_SCENE_H
#define PHONGD_SCENE_H

#include <stddef.h>
#include <stdint.h>

#include "phong.h"
#include "problem.h"

/* The limits a scene is validated against: named data, with the contract's
 * defaults. The daemon's configuration (service/config.h) carries one. */
#define PHONGD_DEFAULT_MAX_BODY   (8u * 1024u * 1024u) /* bytes */
#define PHONGD_DEFAULT_MAX_PIXELS (4096u * 4096u)      /* width * height */
#define PHONGD_DEFAULT_MAX_POINTS 1000000u
#define PHONGD_DEFAULT_MAX_LIGHTS 64u
/* Work: samples times (1 + non-ambient lights), see scene_work(); what the
 * largest accepted request costs is measured in tests/RELIABILITY.md. */
#define PHONGD_DEFAULT_MAX_WORK   ((uint64_t)1 << 31)

struct limits {
    size_t max_body;     /* request body bytes; more is 413 */
    uint64_t max_pixels; /* image.width * image.height; more is 422 */
    size_t max_points;   /* points on /v1/intensities; more is 422 */
    size_t max_lights;   /* lights; more is 422 */
    uint64_t max_work;   /* scene_work(); more is 422 at /image or /points */
};

/* The contract's default limits. */
static inline struct limits limits_default(void)
{
    struct limits l = {PHONGD_DEFAULT_MAX_BODY, PHONGD_DEFAULT_MAX_PIXELS,
                       PHONGD_DEFAULT_MAX_POINTS, PHONGD_DEFAULT_MAX_LIGHTS,
                       PHONGD_DEFAULT_MAX_WORK};
    return l;
}

enum scene_endpoint {
    SCENE_FOR_RENDER,      /* POST /v1/render: "points" and "terms" are errors */
    SCENE_FOR_INTENSITIES  /* POST /v1/intensities: "points" required, "terms" allowed */
};

struct scene {
    struct phong_scene core;     /* core.lights points into lights below */
    struct phong_light *lights;  /* owned */
    double (*points)[3];         /* owned; npoints of them (intensities only) */
    size_t npoints;
    bool terms;                  /* "terms": true on /v1/intensities */
};

/* Parses and validates len bytes of JSON (need not be NUL-terminated).
 * Returns 0 and fills *out (release with scene_free), or -1 and fills *err;
 * on error *out holds nothing to free. Out of memory is a 500 problem. */
int scene_parse(const char *body, size_t len, enum scene_endpoint endpoint,
                const struct limits *limits, struct scene *out, struct problem *err);

/* The same; a large "points" array on /v1/intensities is read by up to
 * threads threads (json_check's JSON_CHECK_POINT_THREADS). */
int scene_parse_threads(const char *body, size_t len, enum scene_endpoint endpoint,
                        const struct limits *limits, unsigned threads, struct scene *out,
                        struct problem *err);

/* The work a validated scene asks for, the unit of --max-work: for a render
 * w * h * samples^2 * (1 + m) over the region's w x h, for intensities
 * npoints * (1 + m), m the lights that are not ambient (the two default
 * lights count one). Saturates at UINT64_MAX. scene_parse() refuses a scene
 * whose work is over limits->max_work (422 at /image or /points), after
 * every other check has passed and before anything but the scene itself
 * (and its points) is allocated. */
uint64_t scene_work(const struct scene *sc, enum scene_endpoint endpoint);

/* Frees what scene_parse allocated; safe on a zeroed struct. */
void scene_free(struct scene *sc);

#endif
