/* canonical.c -- a validated scene as canonical bytes (see scene.h, scene_canonical).
 *
 * The form, version 2 (all integers little-endian, whatever the host):
 *
 *   "phongd-scene/2" NUL                     magic, so that a later form never collides
 *   u8  endpoint                             0 render, 1 intensities
 *   f64 center[3], radius
 *   f64 material ambient[3] diffuse[3] specular[3] emission[3] shininess
 *   u64 nlights, then per light:
 *       u32 type; f64 color[3] position[3] direction[3] attenuation[3] cutoff exponent
 *       ambient[3] diffuse[3] specular[3]
 *   u32 projection; f64 eye[3] look_at[3] up[3] fov view_height
 *   u32 specular_model; u8 local_viewer
 *   u32 width height; f64 background[3]; u32 samples bit_depth encoding; u8 alpha;
 *   u32 region[4]
 *   u32 format term (1.1); f64 material_given ambient[3] diffuse[3] specular[3]
 *       emission[3] shininess (the request's material: with a term, the core's
 *       holds only that term's coefficients)
 *   u8  terms; u64 npoints, then f64 points[npoints][3]
 *
 * An f64 is the IEEE 754 bits of the double, so two scenes share the form
 * exactly when every member has the same value bit for bit: 1, 1.0 and 1e0
 * agree (the parser has turned them into the same double), 0 and -0 do not
 * (a different form where the answer may be the same costs a cache miss; the
 * same form for different answers would be a wrong answer).
 *
 * Every member of the structs is written. The assertions below pin their
 * sizes: a member added to phong.h or scene.h stops the build here until it
 * is added to the form (and the form's version bumped if its meaning changes).
 */
#include "scene.h"

#include <string.h>

#if UINTPTR_MAX == 0xffffffffffffffffu && !defined(__ILP32__)
_Static_assert(sizeof(struct phong_light) == 192, "a phong_light member is missing from the form");
_Static_assert(sizeof(struct phong_material) == 104,
               "a phong_material member is missing from the form");
_Static_assert(sizeof(struct phong_camera) == 96, "a phong_camera member is missing from the form");
_Static_assert(sizeof(struct phong_image) == 64, "a phong_image member is missing from the form");
_Static_assert(sizeof(struct phong_scene) == 320, "a phong_scene member is missing from the form");
_Static_assert(sizeof(struct scene) == 464, "a scene member is missing from the form");
#endif

/* A small buffer in front of the sink, so that it sees a few large writes. */
struct out {
    scene_sink *sink;
    void *cls;
    size_t n;
    unsigned char buf[512];
};

static void flush(struct out *o)
{
    if (o->n) o->sink(o->cls, o->buf, o->n);
    o->n = 0;
}

static void put(struct out *o, const void *p, size_t n)
{
    if (o->n + n > sizeof o->buf) flush(o);
    if (n > sizeof o->buf) {
        o->sink(o->cls, p, n);
        return;
    }
    memcpy(o->buf + o->n, p, n);
    o->n += n;
}

static void u8(struct out *o, unsigned v)
{
    unsigned char b = (unsigned char)v;
    put(o, &b, 1);
}

static void u64le(struct out *o, uint64_t v, size_t bytes)
{
    unsigned char b[8];
    for (size_t i = 0; i < bytes; i++) b[i] = (unsigned char)(v >> (8 * i));
    put(o, b, bytes);
}

static void u32(struct out *o, uint32_t v) { u64le(o, v, 4); }
static void u64(struct out *o, uint64_t v) { u64le(o, v, 8); }

static void f64(struct out *o, double d)
{
    uint64_t bits;
    memcpy(&bits, &d, sizeof bits);
    u64(o, bits);
}

static void f64s(struct out *o, const double *d, size_t n)
{
    for (size_t i = 0; i < n; i++) f64(o, d[i]);
}

static void light(struct out *o, const struct phong_light *l)
{
    u32(o, (uint32_t)l->type);
    f64s(o, l->color, 3);
    f64s(o, l->position, 3);
    f64s(o, l->direction, 3);
    f64s(o, l->attenuation, 3);
    f64(o, l->cutoff);
    f64(o, l->exponent);
    f64s(o, l->ambient, 3);
    f64s(o, l->diffuse, 3);
    f64s(o, l->specular, 3);
}

void scene_canonical(const struct scene *sc, enum scene_endpoint endpoint, scene_sink *sink,
                     void *cls)
{
    struct out o;
    o.sink = sink;
    o.cls = cls;
    o.n = 0;
    static const char magic[] = "phongd-scene/2";
    put(&o, magic, sizeof magic); /* with its NUL */
    u8(&o, endpoint == SCENE_FOR_INTENSITIES ? 1 : 0);

    const struct phong_scene *c = &sc->core;
    f64s(&o, c->center, 3);
    f64(&o, c->radius);
    const struct phong_material *m = &c->material;
    f64s(&o, m->ambient, 3);
    f64s(&o, m->diffuse, 3);
    f64s(&o, m->specular, 3);
    f64s(&o, m->emission, 3);
    f64(&o, m->shininess);

    u64(&o, (uint64_t)c->nlights);
    for (size_t i = 0; i < c->nlights; i++) light(&o, &c->lights[i]);

    const struct phong_camera *cam = &c->camera;
    u32(&o, (uint32_t)cam->projection);
    f64s(&o, cam->eye, 3);
    f64s(&o, cam->look_at, 3);
    f64s(&o, cam->up, 3);
    f64(&o, cam->fov);
    f64(&o, cam->view_height);

    u32(&o, (uint32_t)c->specular_model);
    u8(&o, c->local_viewer);

    const struct phong_image *im = &c->image;
    u32(&o, im->width);
    u32(&o, im->height);
    f64s(&o, im->background, 3);
    u32(&o, im->samples);
    u32(&o, im->bit_depth);
    u32(&o, (uint32_t)im->encoding);
    u8(&o, im->alpha);
    for (int i = 0; i < 4; i++) u32(&o, im->region[i]);

    /* 1.1: the format (a PNG and an EXR of one scene are different answers)
     * and the term, and the material as the request gave it */
    u32(&o, (uint32_t)sc->format);
    u32(&o, (uint32_t)sc->term);
    const struct phong_material *g = &sc->material_given;
    f64s(&o, g->ambient, 3);
    f64s(&o, g->diffuse, 3);
    f64s(&o, g->specular, 3);
    f64s(&o, g->emission, 3);
    f64(&o, g->shininess);

    u8(&o, sc->terms);
    u64(&o, (uint64_t)sc->npoints);
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__ && \
    defined(__FLOAT_WORD_ORDER__) && __FLOAT_WORD_ORDER__ == __ORDER_LITTLE_ENDIAN__
    /* the host's doubles are the form's bytes: one write for all the points */
    flush(&o);
    if (sc->npoints) sink(cls, sc->points, sc->npoints * sizeof sc->points[0]);
#else
    for (size_t i = 0; i < sc->npoints; i++) f64s(&o, sc->points[i], 3);
#endif
    flush(&o);
}
