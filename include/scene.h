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
 * The contract (api/scene-v1.1.md) is the source: every default filled in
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

/* image.format (1.1): the encoding of a render. */
enum scene_format {
    SCENE_FORMAT_PNG, /* image/png: core.image.bit_depth 8 or 16 */
    SCENE_FORMAT_EXR  /* image/x-exr: core.image.bit_depth 16 (half) or 32 (float), linear */
};

/* image.term (1.1): which of the contract's terms a render shows in place of I. */
enum scene_term {
    SCENE_TERM_ALL,
    SCENE_TERM_EMISSION,
    SCENE_TERM_AMBIENT,
    SCENE_TERM_DIFFUSE,
    SCENE_TERM_SPECULAR
};

struct scene {
    /* core.lights points into lights below. For SCENE_FOR_RENDER with a term
     * other than SCENE_TERM_ALL, core.material holds that term's coefficient
     * only (the others are 0: see scene.c, "image.term"), so that any
     * renderer of core draws the term; material_given is the request's. */
    struct phong_scene core;
    struct phong_material material_given;
    enum scene_format format;    /* image.format, "png" by default */
    enum scene_term term;        /* image.term, "all" by default */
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
 * threads threads of pool (util/pool.h; NULL: the calling thread alone;
 * json_check's JSON_CHECK_POINT_THREADS). */
struct pool;
int scene_parse_threads(const char *body, size_t len, enum scene_endpoint endpoint,
                        const struct limits *limits, unsigned threads, struct pool *pool,
                        struct scene *out, struct problem *err);

/* The material that renders term t alone (image.term, 1.1): every
 * coefficient of the other terms set to 0 (emission ke, ambient ka, diffuse
 * kd, specular ks; shininess kept); SCENE_TERM_ALL changes nothing. Exact on
 * every core path (scene.c says why). scene_parse applies it to core.material
 * of a render. */
void scene_term_material(enum scene_term t, struct phong_material *m);

/* Where scene_canonical() writes: called with consecutive pieces of the form. */
typedef void scene_sink(void *cls, const void *bytes, size_t len);

/* The normalized scene as canonical bytes, for ETags and cache keys: every
 * member of a validated *sc (every default filled in, so {"sphere": {}} and
 * the same scene spelled out in full give the same bytes), each number by
 * its IEEE 754 bits, the lights and the points in order, and the endpoint.
 * Two scenes give the same bytes exactly when their structs are equal member
 * for member; the layout is in src/scene/canonical.c. The bytes are passed to
 * sink(cls, ...) in pieces (24 bytes per point, 188 per light, on top of about 330
 * more); nothing is allocated, nothing can fail. */
void scene_canonical(const struct scene *sc, enum scene_endpoint endpoint, scene_sink *sink,
                     void *cls);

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
