/* phong_colour.h -- private to src/core/: the output transfer
 * (phong_colour.c): sRGB, quantisation, the 8-bit tables, writing a pixel
 * in the render's output (codes or linear doubles). Not part of the API. */
#ifndef PHONGD_PHONG_COLOUR_H
#define PHONGD_PHONG_COLOUR_H

#include "phong.h"

/* 8-bit output codes by threshold (phong_colour.c): thr[q] is the smallest double
 * whose code is q (thr[0] = -inf, thr[256] = +inf), start[b] the code of
 * b / BUCKETS. */
#define PHONG__ENC8_BUCKETS 4096
struct phong__enc8 {
    double thr[257];
    uint8_t start[PHONG__ENC8_BUCKETS + 1];
    unsigned maxstep; /* most thresholds inside one bucket (1: one step suffices) */
    float fthr[257];  /* the smallest float whose code is q: the same codes for float inputs */
};
const struct phong__enc8 *phong__enc8_table(bool srgb);

/* The 8-bit code of v (clamped to [0, 1]): exactly phong_quantize(v, 8), or
 * with the sRGB table phong_quantize(phong_srgb_encode(v), 8). */
static inline uint32_t phong__encode8(const struct phong__enc8 *e, double v)
{
    if (!(v > 0)) v = 0;
    if (v > 1) v = 1;
    /* at most one threshold per bucket (thresholds are >= 1 / (255 * 12.92)
     * apart, sRGB's steepest slope; a bucket is 1 / 4096): one step */
    uint32_t q = e->start[(uint32_t)(v * PHONG__ENC8_BUCKETS)];
    return q + (v >= e->thr[q + 1]);
}

/* One render's output: codes of bits 8 or 16, or linear doubles. */
struct phong__out {
    bool linear;            /* PHONG_OUTPUT_LINEAR: doubles, unclamped; the fields up to
                               t8 are then unused but ch, kk, alpha and bgl */
    unsigned bits, ch, kk;
    bool srgb, alpha;
    double bgc[3];          /* the background, clamped (codes) */
    uint32_t bgq[3];        /* its codes */
    double bgl[3];          /* the background as given (linear) */
    const struct phong__enc8 *t8, *lin8; /* 8 bit: this image's table, and the linear one (alpha) */
};

void phong__out_init(const struct phong_scene *s, enum phong_output output, struct phong__out *o);
/* Bytes of one pixel: ch x (1, 2 or 8). */
size_t phong__pixel_bytes(const struct phong__out *o);
/* The code of the clamped colour channel v in this image's encoding (codes). */
uint32_t phong__encode(const struct phong__out *o, double v);
/* Writes the codes q[0..ch) of pixel col of row (codes). */
void phong__put(const struct phong__out *o, void *row, uint32_t col, const uint32_t q[4]);
/* Writes the background pixel at col of row (either output). */
void phong__put_background(const struct phong__out *o, void *row, uint32_t col);
/* Writes the pixel whose hit samples sum to sum[] (clamped colours for
 * codes, I itself for linear), nhit of the kk samples hitting: the one
 * definition of a pixel's value. */
void phong__finish_pixel(const struct phong__out *o, void *row, uint32_t col, const double sum[3],
                         unsigned nhit);

#endif
