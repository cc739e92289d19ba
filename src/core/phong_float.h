/* phong_float.h -- private to src/core/: the FLOAT kernel (phong_float.c)
 * and its context, seen by the dispatcher and the kernel only. Not part of
 * the API. */
#ifndef PHONGD_PHONG_FLOAT_H
#define PHONGD_PHONG_FLOAT_H

#include "core/phong_colour.h"
#include "core/phong_shade.h"

/* the float path's scene constants, in units of r relative to C */
struct phong__flight {
    enum phong_light_type type; /* never ambient: ambient lights are in base */
    float L[3], pos[3], S[3];
    float kc, kl, kq, cosc, expo; /* cosc: 1 - cos(cutoff) (the cone test is on 1 - c) */
    int cone, has_s;
    float wa[3], wd[3], ws[3];
};

struct phong__fctx {
    float w[3], u[3], v[3], LA[3], Vinf[3];
    float gl, shin;
    uint32_t ishin; /* shininess if it is an integer in [1, 2^20], else 0 */
    int persp, localv, inside, blinn, nl;
    float base[3];
    struct phong__flight l[PHONG__MAXL];
};

/* The float constants of a scene; false (f unspecified) if the scene is
 * outside the range where the float path holds the bound */
bool phong__fctx_init(const struct phong__ctx *x, struct phong__fctx *f);
/* The pixels of a float row the kernel cannot certify: their bytes are to be
 * written by the DOUBLE path after the kernel returns. */
#define PHONG__FALLBACK_MAX 512 /* at least one float batch's pixels */
struct phong__fallback {
    uint32_t n;
    uint32_t col[PHONG__FALLBACK_MAX]; /* image columns, ascending */
};
/* Renders pixels c0, c0 + 1, ... of row j (8-bit codes) by the float
 * batches and appends to fb the ones it cannot certify. Stops at c1, or
 * before a batch whose pixels might not fit into fb; returns the column
 * where it stopped (more than c0 if fb had room for a batch: an empty fb
 * always has). Every pixel from c0 to that column is written (the listed
 * ones provisionally). */
uint32_t phong__render_row_float(const struct phong__fctx *F, const struct phong__ctx *x,
                                 const struct phong__out *o, uint32_t j, uint32_t c0, uint32_t c1,
                                 void *row, struct phong__fallback *fb);

#endif
